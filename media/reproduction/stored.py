"""The stored sweep results of media/reproduction/results: read them, or unpack one for ``warplane``.

    python media/reproduction/stored.py unpack FOLDER OUT      # OUT/points/<key>.json, then: warplane phase-diagram OUT

A stored (packed) sweep folder holds ``points.json`` -- the point files of the sweep (averages, phase,
C_yy zeros, ``flow_stopped_at``, ...), one JSON object a line in one list, in the order
``warplane.sweep.load_results`` gives them -- ``series.npz`` (Phi(t), Phi_y(t), u_d(t) of every point,
thinned, written by ``pack_sweep.py``) and the configuration(s) the sweep ran with (``*.toml``).
One file instead of a file per point keeps the repository small; :func:`load_points` reads either
form, so every script here takes a stored folder or a sweep directory of ``warplane sweep``
(``points/*.json``) alike.
"""

import argparse
import json
import shutil
import sys
from pathlib import Path

POINTS_FILE = "points.json"


def load_points(folder) -> list:
    """The finished points of ``folder``: ``points.json`` of a stored folder, else the point files of a
    sweep directory (``warplane.sweep.load_results``)."""
    folder = Path(folder)
    f = folder / POINTS_FILE
    if f.is_file():
        rows = json.loads(f.read_text())
        if not isinstance(rows, list) or not all(isinstance(r, dict) and "key" in r for r in rows):
            raise ValueError(f"{str(f)!r} is not a list of point records")
        return rows
    from warplane.sweep import load_results

    return load_results(folder)


def is_sweep_folder(folder) -> bool:
    """Whether ``folder`` holds points (``points.json`` or ``points/``)."""
    folder = Path(folder)
    return (folder / POINTS_FILE).is_file() or (folder / "points").is_dir()


def write_points(folder, rows) -> Path:
    """Write ``rows`` (point dicts) as ``folder/points.json``, one record a line, sorted by key as the
    point files of a sweep directory are."""
    rows = sorted(rows, key=lambda r: r["key"])
    keys = [r["key"] for r in rows]
    if len(set(keys)) != len(keys):
        raise ValueError(f"points.json for {str(folder)!r}: a key appears twice")
    text = "[\n" + ",\n".join(json.dumps(r) for r in rows) + "\n]\n"
    path = Path(folder) / POINTS_FILE
    path.write_text(text)
    return path


def unpack(folder, out) -> int:
    """Write the points of stored ``folder`` as ``out/points/<key>.json`` (and copy its configs and
    ``series.npz``), so that ``warplane phase-diagram out`` draws them; returns the number of points."""
    folder, out = Path(folder), Path(out)
    rows = load_points(folder)
    (out / "points").mkdir(parents=True, exist_ok=True)
    for r in rows:
        (out / "points" / f"{r['key']}.json").write_text(json.dumps(r, indent=1))
    for f in list(folder.glob("*.toml")) + [folder / "series.npz"]:
        if f.is_file():
            shutil.copyfile(f, out / f.name)
    return len(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    u = sub.add_parser("unpack", help="write a stored folder's points as a sweep directory's point files")
    u.add_argument("folder")
    u.add_argument("out")
    a = ap.parse_args(argv)
    n = unpack(a.folder, a.out)
    print(f"{n} points written to {Path(a.out) / 'points'}")


if __name__ == "__main__":
    sys.exit(main())
