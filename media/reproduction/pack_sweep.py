"""Pack a finished sweep directory into a small folder for the repository.

    python media/reproduction/pack_sweep.py SWEEP_DIR [SWEEP_DIR ...] --out media/reproduction/results/NAME \
        [--every 10] [--append]

Gathers each sweep's point files (``points/*.json``: averages, phase, C_yy zeros, flow_stopped_at) into
one file, ``OUT/points.json`` (read by ``stored.load_points``), copies its ``sweep.toml`` as
``OUT/<sweep name>.toml`` (as ``OUT/<sweep directory's name>.toml`` where another config of the sweep's
name is there already), and writes ``OUT/series.npz``:
Phi(t), Phi_y(t), u_d(t) of every point, float32, one sample every ``--every`` time units, under the
keys ``<point key>__time``, ``<point key>__order_parameter``, ... .  The full series (``points/*.npz``)
stay in the sweep directory.  ``python media/reproduction/stored.py unpack OUT DIR`` writes the points
back as ``DIR/points/*.json``, from which ``warplane phase-diagram DIR`` draws Fig. 4 (seeds of one
state point are averaged); ``--relabel`` needs the full series and is not available there.
``--append`` adds the sweeps to an existing packed folder (its points and series stay; a point key
that is there already is an error), so that a later seed joins the stored ones without their full
series.
"""

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from stored import POINTS_FILE, load_points, write_points  # noqa: E402
from warplane.io import atomic_write  # noqa: E402
from warplane.sweep import CONFIG_FILE, POINTS_DIR, SweepConfig, load_results, load_series  # noqa: E402

SERIES = ("order_parameter", "order_parameter_y", "drift_velocity")


def config_target(sweep_dir: Path, out: Path) -> Path:
    """Where the sweep's ``sweep.toml`` goes in ``out``: ``<run name>.toml``, unless a different config
    of that name is stored there already (a later seed of the same sweep, appended): then
    ``<sweep directory's name>.toml``, so that the configs of every packed sweep stay."""
    src = (sweep_dir / CONFIG_FILE).read_bytes()
    names = (SweepConfig.load(sweep_dir / CONFIG_FILE).run.name, sweep_dir.name)
    for name in names:
        target = out / f"{name}.toml"
        if not target.is_file() or target.read_bytes() == src:
            return target
    raise ValueError(f"{str(out)!r} holds other configs named {names[0]}.toml and {names[1]}.toml: "
                     f"rename the sweep directory {str(sweep_dir)!r}")


def pack(sweep_dirs, out, every: float, append: bool = False) -> dict:
    """Gather the point files and thin the series of ``sweep_dirs`` into ``out``; returns counts.
    ``append``: keep what ``out`` holds and add to it (a key present in both is an error)."""
    if not every > 0:
        raise ValueError(f"--every must be a positive time, got {every!r}")
    out = Path(out)
    arrays, rows = {}, []
    if append:
        if not (out / "series.npz").is_file() or not (out / POINTS_FILE).is_file():
            raise ValueError(f"--append: {str(out)!r} is not a packed folder (no series.npz, {POINTS_FILE})")
        with np.load(out / "series.npz") as z:
            arrays = {k: z[k] for k in z.files}
        rows = load_points(out)
    sweeps = [(d, load_results(d)) for d in map(Path, sweep_dirs)]    # every check before anything is written
    for d, results in sweeps:
        if not results:
            raise ValueError(f"{str(d)!r} holds no finished state points ({POINTS_DIR}/*.json)")
        for r in results:
            if f"{r['key']}__time" in arrays:
                raise ValueError(f"point {r['key']!r} of {str(d)!r} is already in {str(out)!r}")
    out.mkdir(parents=True, exist_ok=True)
    for d, results in sweeps:
        if (d / CONFIG_FILE).is_file():
            shutil.copyfile(d / CONFIG_FILE, config_target(d, out))
        for r in results:
            key = r["key"]
            rows.append(r)
            s = load_series(d, key)
            t = s["time"]
            stride = max(1, int(round(every / float(t[1] - t[0])))) if t.size > 1 else 1
            arrays[f"{key}__time"] = t[::stride].astype(np.float32)
            for name in SERIES:
                arrays[f"{key}__{name}"] = s[name][::stride].astype(np.float32)
    with atomic_write(out / "series.npz", "wb") as fh:
        np.savez_compressed(fh, **arrays)
    write_points(out, rows)
    return {"points": len(rows), "series": out / "series.npz"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dirs", nargs="+")
    ap.add_argument("--out", required=True)
    ap.add_argument("--every", type=float, default=10.0, help="time between kept samples of the series")
    ap.add_argument("--append", action="store_true", help="add to an existing packed folder")
    a = ap.parse_args(argv)
    info = pack(a.sweep_dirs, a.out, a.every, a.append)
    print(json.dumps({k: str(v) for k, v in info.items()}))


if __name__ == "__main__":
    main()
