"""The sweep directory: ``sweep.toml``, the point files and what reads them.

Every point is written to ``DIR/points/<key>.json`` (scalars) and ``DIR/points/<key>.npz`` (the
series) as soon as it is done, atomically (the series first: a .json file marks a finished point).
:func:`prepare_directory` creates a sweep directory or checks that it holds the same sweep (equal
result-defining keys); :func:`load_results`, :func:`load_series` and :func:`load_failures` read the
stored points; :func:`relabel_points` recomputes their scalars with this version's
:func:`~warplane.sweep.point_result`.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import Params
from .config import CHECKPOINT_DIR, CONFIG_FILE, CSV_FILE, FAILED_PHASE, POINT_FORMAT, POINTS_DIR, StatePoint, SweepConfig
from .results import point_result


def _write_point(points_dir: Path, result: dict, series: dict) -> None:
    """The series (.npz) first, then the scalars (.json): a .json file marks a finished point."""
    from ..io.atomic import atomic_write

    with atomic_write(points_dir / f"{result['key']}.npz", "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in series.items()})
    _write_point_scalars(points_dir, result)


def _write_point_scalars(points_dir: Path, result: dict) -> None:
    from ..io.atomic import atomic_write_text

    atomic_write_text(points_dir / f"{result['key']}.json", json.dumps(result, indent=1) + "\n")


def _point_problem(path: Path) -> tuple[dict | None, str | None]:
    """(the point file's content, None), or (None, why it cannot be used)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        return None, f"cannot be read ({err.strerror or err})"
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        return None, f"is not valid JSON ({err})"
    if not isinstance(data, dict) or data.get("format") != POINT_FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        return None, f"is not a warplane point file (format {found!r}, expected {POINT_FORMAT!r})"
    return data, None


def _read_point(path: Path, unusable: str | None = None) -> dict | None:
    """A point file's content, or None; with ``unusable`` (what happens to such a point) a file that
    exists but cannot be used is reported by a RuntimeWarning naming it."""
    data, why = _point_problem(path)
    if why is not None and unusable is not None:
        warnings.warn(f"the point file {path} {why}; {unusable}", RuntimeWarning, stacklevel=2)
    return data


def prepare_directory(config: SweepConfig, out_dir: str | Path, overwrite: bool = False,
                      resume: bool = False) -> Path:
    """Create or check a sweep directory.  A directory holding the same sweep (equal result-defining
    keys) is continued; another sweep, or other files, are refused unless ``overwrite`` (which
    removes the sweep's files only: sweep.toml, points/*.json|npz, checkpoints/*.npz, phase_diagram.*)."""
    from ..io.atomic import atomic_write_text

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output path {str(out)!r} exists and is not a directory")
    stored_path = out / CONFIG_FILE
    if overwrite and out.is_dir():
        for f in (list((out / POINTS_DIR).glob("*.json")) + list((out / POINTS_DIR).glob("*.npz"))
                  + list((out / CHECKPOINT_DIR).glob("*.npz"))):
            f.unlink()
        for f in [stored_path] + list(out.glob("phase_diagram*.png")) + list(out.glob("phase_diagram*.pdf")) + [
                out / CSV_FILE]:
            if f.is_file():
                f.unlink()
    if stored_path.is_file():
        stored = SweepConfig.load(stored_path)
        diff = stored.differences(config)
        if diff:
            raise ValueError(f"{stored_path} holds a different sweep ({'; '.join(diff)}); a sweep is continued "
                             f"only with the same configuration: use --overwrite to start it again, or another "
                             f"--out directory")
    else:
        if resume:
            raise ValueError(f"{str(out)!r} holds no sweep to resume ({CONFIG_FILE} is missing)")
        if not overwrite and out.is_dir() and any(out.iterdir()):
            raise ValueError(f"output directory {str(out)!r} already exists, is not empty and holds no "
                             f"{CONFIG_FILE}; use --overwrite or another --out directory")
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(stored_path, config.to_toml())
    (out / POINTS_DIR).mkdir(exist_ok=True)
    remove_leftovers(out)
    return out


def remove_leftovers(out_dir: str | Path) -> list[Path]:
    """Remove the temporary files warplane's writers leave when killed (``.<file>.<random>.tmp``) in a
    sweep directory: of its own files at the top, of any file in points/ and checkpoints/."""
    from ..io.atomic import leftover_temporaries

    out = Path(out_dir)
    found = leftover_temporaries(out, [CONFIG_FILE, CSV_FILE]) + [
        p for p in leftover_temporaries(out) if p.name.startswith(".phase_diagram")]
    found += leftover_temporaries(out / POINTS_DIR) + leftover_temporaries(out / CHECKPOINT_DIR)
    for p in found:
        p.unlink(missing_ok=True)
    return found


def finished_keys(out_dir: str | Path) -> set[str]:
    """Keys of the points with a complete result file."""
    d = Path(out_dir) / POINTS_DIR
    return ({p.stem for p in d.glob("*.json") if _read_point(p, "the point is computed again") is not None}
            if d.is_dir() else set())


RESULT_FIELDS = (("V0", float), ("friction_ratio", float), ("ax", float), ("L", float), ("N", int),
                 ("seed", int), ("order_parameter", float), ("order_parameter_std", float),
                 ("order_parameter_y", float), ("drift_velocity", float), ("drift_velocity_std", float),
                 ("phase", "U10"), ("key", "U128"))


def load_results(out_dir: str | Path, as_array: bool = False, failed: bool = False):
    """The finished points of a sweep directory: a list of dicts (the point files), in the sweep's
    order when ``sweep.toml`` is there, or with ``as_array`` a numpy structured array of RESULT_FIELDS.
    Points whose simulation failed (``phase`` = ``"failed"``, :func:`failure_result`) are left out;
    ``failed=True`` returns only those (see also :func:`load_failures`)."""
    out = Path(out_dir)
    d = out / POINTS_DIR
    if not d.is_dir():
        raise ValueError(f"{str(out)!r} is not a sweep directory ({POINTS_DIR}/ is missing)")
    results = {p.stem: r for p in sorted(d.glob("*.json"))
               if (r := _read_point(p, "it is left out (run the sweep again to recompute it)")) is not None}
    order = list(results)
    if (out / CONFIG_FILE).is_file():
        keys = [pt.key for pt in SweepConfig.load(out / CONFIG_FILE).points()]
        order = [k for k in keys if k in results] + [k for k in order if k not in set(keys)]
    rows = [results[k] for k in order if (results[k].get("phase") == FAILED_PHASE) == bool(failed)]
    if failed:
        return rows
    if not as_array:
        return rows
    arr = np.zeros(len(rows), dtype=[(n, t) for n, t in RESULT_FIELDS])
    for i, r in enumerate(rows):
        for n, _ in RESULT_FIELDS:
            arr[i][n] = r[n]
    return arr


def load_failures(out_dir: str | Path) -> list[dict]:
    """The failure records of a sweep directory: the points whose simulation failed (``key``,
    ``error``, ``error_step``, the point's values and ``params``)."""
    return load_results(out_dir, failed=True)


def load_series(out_dir: str | Path, key: str) -> dict[str, np.ndarray]:
    """The recorded series of one point (the columns of ``thermo()``: step, time, order_parameter,
    order_parameter_y, drift_velocity, energies ...)."""
    path = Path(out_dir) / POINTS_DIR / f"{key}.npz"
    if not path.is_file():
        raise ValueError(f"no series file {str(path)!r}")
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


@dataclass(frozen=True)
class _StoredCorrelation:
    """The C_yy first zeros a point file keeps, in the shape :func:`point_result` reads."""

    first_zero_x: float
    first_zero_y: float
    dx: float
    n_frames: int

    def zero_crossings(self, still: float = 0.0) -> tuple[float, float, float]:
        return self.first_zero_x, self.first_zero_y, self.dx


@dataclass(frozen=True)
class _StoredDemixing:
    """The species-demixing fields a point file keeps (``species_demixing*``), in the shape
    :func:`point_result` reads, so that a relabel splits the new label by the stored psi."""

    fields: tuple

    def as_fields(self) -> dict:
        return dict(self.fields)


def relabel_points(out_dir: str | Path) -> list[tuple[str, str, str]]:
    """Recompute every finished point's stored scalars (phase label, flow_stopped_at, averages) from its
    series file, stored C_yy zeros and stored psi with this version's :func:`point_result` (so that
    ``phase_demixing`` follows the new label; run details such as
    device and wall time are kept), rewriting (atomically) the .json files that change -- e.g. after
    a change of the classification criteria.  Returns (key, old phase, new phase) for each rewritten
    file."""
    out = Path(out_dir)
    changed = []
    for r in load_results(out):
        corr = None
        if r.get("cyy_frames"):
            zero = [math.nan if r.get(k) is None else float(r[k]) for k in ("cyy_first_zero_x", "cyy_first_zero_y")]
            corr = _StoredCorrelation(zero[0], zero[1], float(r["cyy_cell"]), int(r["cyy_frames"]))
        dmx = None
        if "species_demixing" in r:
            dmx = _StoredDemixing(tuple((k, v) for k, v in r.items() if k.startswith("species_demixing")))
        point = StatePoint(Params.from_dict(r["params"]), int(r["seed"]), r.get("seed_mode", "shared"))
        new = {**r, **point_result(point, load_series(out, r["key"]), r["average_from"], corr, demixing=dmx)}
        if new != r:
            _write_point_scalars(out / POINTS_DIR, new)
            changed.append((r["key"], r["phase"], new["phase"]))
    return changed

