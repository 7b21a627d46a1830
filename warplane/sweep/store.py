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


#: The fields every point file holds, with the JSON types they may have (None: null allowed).
_COMMON_FIELDS = (("key", (str,)), ("V0", (float,)), ("friction_ratio", (float,)), ("ax", (float,)),
                  ("L", (float,)), ("N", (int,)), ("seed", (int,)), ("params", (dict,)), ("phase", (str,)))
#: ... and those of a finished (not failed) point.
_DONE_FIELDS = (("steps", (int,)), ("t_end", (float,)), ("average_from", (float,)),
                ("order_parameter", (float,)), ("order_parameter_std", (float,)), ("order_parameter_y", (float,)),
                ("drift_velocity", (float,)), ("drift_velocity_std", (float,)))
#: Optional fields that the readers use, with their types.
_OPTIONAL_FIELDS = (("samples_averaged", (int,)), ("seed_mode", (str,)), ("derived_seed", (int,)),
                    ("sort_every", (int,)), ("precision", (str,)), ("cyy_frames", (int,)),
                    ("cyy_cell", (float, None)), ("cyy_first_zero_x", (float, None)),
                    ("cyy_first_zero_y", (float, None)), ("species_demixing", (float, None)),
                    ("phase_demixing", (str, None)), ("flow_stopped_at", (float, None)),
                    ("error", (str,)), ("error_step", (int, None)))


def _json_type_ok(value, types) -> bool:
    if value is None:
        return None in types
    if isinstance(value, bool):
        return False
    if float in types and isinstance(value, (int, float)):
        return True
    return any(t is not None and t is not float and isinstance(value, t) for t in types)


def _type_name(types) -> str:
    names = {str: "a string", int: "an integer", float: "a number", dict: "a table", None: "null"}
    return " or ".join(names[t] for t in types)


def _schema_problem(data: dict) -> str | None:
    """Why a point file's content (of the right format) cannot be used, or None."""
    failed = data.get("phase") == FAILED_PHASE
    fields = _COMMON_FIELDS + (() if failed else _DONE_FIELDS)
    missing = [k for k, _ in fields if k not in data]
    if failed and "error" not in data:
        missing.append("error")
    if missing:
        return f"lacks the field(s) {missing}"
    for key, types in fields + _OPTIONAL_FIELDS:
        if key in data and not _json_type_ok(data[key], types):
            return f"has a field {key!r} that is not {_type_name(types)} ({data[key]!r:.60})"
    for key in ("V0", "friction_ratio", "ax", "L") + (() if failed else (
            "t_end", "average_from", "order_parameter", "order_parameter_std", "order_parameter_y",
            "drift_velocity", "drift_velocity_std")):
        if not math.isfinite(data[key]):
            return f"has a field {key!r} that is not finite ({data[key]!r})"
    return None


def _stored_point(data: dict) -> StatePoint:
    """The state point a point file's content describes (ValueError if its params or seed_mode are
    invalid)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        params = Params.from_dict(data["params"])
    return StatePoint(params, int(data["seed"]), data.get("seed_mode", "shared"))


def _identity_problem(path: Path, data: dict) -> str | None:
    """Why a point file's content is not the point its name says, or None."""
    try:
        point = _stored_point(data)
    except (ValueError, TypeError) as err:      # Params' checks, or seed_mode's
        return f"does not describe a valid state point ({err})"
    p = point.params
    for key, value in (("V0", p.V0), ("friction_ratio", p.friction_ratio), ("ax", p.ax), ("L", p.L), ("N", p.N)):
        if data[key] != value:
            return f"has {key} = {data[key]!r} but its 'params' give {value!r}"
    if point.seed_mode != "shared" and data.get("derived_seed") != point.run_seed:
        return f"has derived_seed = {data.get('derived_seed')!r}, not the seed {point.run_seed} of its point"
    if data["key"] != point.key or path.stem != point.key:
        return (f"holds the point {point.key} (its key {data['key']!r}), not the point {path.stem} its name "
                f"says")
    return None


def _config_problem(data: dict, expected: StatePoint, run) -> str | None:
    """Why a point file (of the point ``expected``'s name) was not computed by this sweep, or None."""
    point = _stored_point(data)
    if point.params != expected.params:
        a, b = point.params.to_dict(), expected.params.to_dict()
        diff = [f"{k} = {a.get(k)!r} (the sweep: {b.get(k)!r})" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        return f"was computed with other params ({'; '.join(diff)})"
    if point.seed_mode != expected.seed_mode:
        return f"has seed_mode {point.seed_mode!r}, the sweep {expected.seed_mode!r}"
    if data["phase"] == FAILED_PHASE:
        if data.get("steps") not in (None, run.steps):
            return f"has steps = {data['steps']!r}, the sweep {run.steps}"
        return None
    dt = expected.params.dt
    start = math.ceil(run.average_from / dt - 1e-9)
    checks = [("steps", data["steps"], run.steps), ("average_from", data["average_from"], float(start * dt))]
    if "samples_averaged" in data:
        checks.append(("samples_averaged", data["samples_averaged"],
                       run.steps // run.thermo_every - math.ceil(start / run.thermo_every) + 1))
    if run.precision != "auto" and "precision" in data:
        checks.append(("precision", data["precision"], run.precision))
    for key, have, want in checks:
        if have != want:
            return f"has {key} = {have!r}, the sweep's settings give {want!r}"
    t_end = run.steps * dt
    if abs(data["t_end"] - t_end) > 1e-9 * max(1.0, t_end):
        return f"has t_end = {data['t_end']!r}, the sweep's settings give {t_end!r}"
    if ("species_demixing" in data) != bool(run.demixing_every):
        return ("holds the species demixing psi, the sweep records none (demixing_every = 0)" if "species_demixing"
                in data else f"lacks the species demixing psi of the sweep (demixing_every = {run.demixing_every})")
    if data.get("cyy_frames") and not run.correlation_every:
        return "holds C_yy zeros, the sweep records none (correlation_every = 0)"
    return None


def _point_problem(path: Path, expected: StatePoint | None = None, run=None) -> tuple[dict | None, str | None]:
    """(the point file's content, None), or (None, why it cannot be used): a file that is not a point
    file, lacks a field or has one of the wrong type, holds another point than its name says or, with
    ``expected`` (the sweep's point of that name) and ``run`` (the sweep's [run] settings), was
    computed with other result-defining settings."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        return None, f"cannot be read ({err.strerror or err})"
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        return None, f"is not valid JSON ({err})"
    except RecursionError:
        return None, "is not valid JSON (nested too deeply)"
    if not isinstance(data, dict) or data.get("format") != POINT_FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        return None, f"is not a warplane point file (format {found!r:.60}, expected {POINT_FORMAT!r})"
    why = _schema_problem(data) or _identity_problem(path, data)
    if why is None and expected is not None:
        why = _config_problem(data, expected, run)
    return (None, why) if why is not None else (data, None)


def _read_point(path: Path, unusable: str | None = None, expected: StatePoint | None = None,
                run=None) -> dict | None:
    """A point file's content, or None; with ``unusable`` (what happens to such a point) a file that
    exists but cannot be used (:func:`_point_problem`) is reported by a RuntimeWarning naming it."""
    data, why = _point_problem(path, expected, run)
    if why is not None and unusable is not None:
        warnings.warn(f"the point file {path} {why}; {unusable}", RuntimeWarning, stacklevel=3)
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


def finished_keys(out_dir: str | Path, config: SweepConfig | None = None) -> set[str]:
    """Keys of the points with a complete result file; with ``config`` only the sweep's points whose
    file agrees with it (its name, the point's values, seed and result-defining run settings): a file
    that does not is reported by a warning naming it, and its point is computed again."""
    d = Path(out_dir) / POINTS_DIR
    if not d.is_dir():
        return set()
    again = "the point is computed again"
    if config is None:
        return {p.stem for p in d.glob("*.json") if _read_point(p, again) is not None}
    return {pt.key for pt in config.points() if (d / f"{pt.key}.json").is_file()
            and _read_point(d / f"{pt.key}.json", again, pt, config.run) is not None}


RESULT_FIELDS = (("V0", float), ("friction_ratio", float), ("ax", float), ("L", float), ("N", int),
                 ("seed", int), ("order_parameter", float), ("order_parameter_std", float),
                 ("order_parameter_y", float), ("drift_velocity", float), ("drift_velocity_std", float),
                 ("phase", "U10"), ("key", "U128"))


def _load_points(out: Path) -> tuple[list[dict], list[dict]]:
    """(finished points, failure records) of a sweep directory, each point file read and checked once
    (:func:`_point_problem`; with ``sweep.toml`` against the sweep's points and run settings, in the
    sweep's order): one warning names each file that is left out."""
    d = out / POINTS_DIR
    if not d.is_dir():
        raise ValueError(f"{str(out)!r} is not a sweep directory ({POINTS_DIR}/ is missing)")
    left_out = "it is left out (run the sweep again to recompute it)"
    files = sorted(d.glob("*.json"))
    results = {}
    if (out / CONFIG_FILE).is_file():
        config = SweepConfig.load(out / CONFIG_FILE)
        expected = {pt.key: pt for pt in config.points()}
        for p in files:
            if p.stem not in expected:
                warnings.warn(f"the point file {p} is not a point of the sweep in {out / CONFIG_FILE}; it is "
                              f"left out", RuntimeWarning, stacklevel=3)
            elif (r := _read_point(p, left_out, expected[p.stem], config.run)) is not None:
                results[p.stem] = r
        results = {k: results[k] for k in expected if k in results}
    else:
        results = {p.stem: r for p in files if (r := _read_point(p, left_out)) is not None}
    rows = list(results.values())
    return ([r for r in rows if r["phase"] != FAILED_PHASE], [r for r in rows if r["phase"] == FAILED_PHASE])


def load_results(out_dir: str | Path, as_array: bool = False, failed: bool = False):
    """The finished points of a sweep directory: a list of dicts (the point files), in the sweep's
    order when ``sweep.toml`` is there, or with ``as_array`` a numpy structured array of RESULT_FIELDS.
    Points whose simulation failed (``phase`` = ``"failed"``, :func:`failure_result`) are left out;
    ``failed=True`` returns only those (see also :func:`load_failures`).  A point file that cannot be
    used -- not valid JSON, a field missing or of the wrong type, another point than its name says,
    or (with ``sweep.toml``) not a point of the sweep or computed with other settings -- is left out
    with a RuntimeWarning naming it."""
    done, failures = _load_points(Path(out_dir))
    if failed:
        return failures
    if not as_array:
        return done
    arr = np.zeros(len(done), dtype=[(n, t) for n, t in RESULT_FIELDS])
    for i, r in enumerate(done):
        for n, _ in RESULT_FIELDS:
            arr[i][n] = r[n]
    return arr


def load_failures(out_dir: str | Path) -> list[dict]:
    """The failure records of a sweep directory: the points whose simulation failed (``key``,
    ``error``, ``error_step``, the point's values and ``params``)."""
    return load_results(out_dir, failed=True)


#: The columns of a point's series file that the readers need.
SERIES_COLUMNS = ("step", "time", "order_parameter", "order_parameter_y", "drift_velocity")


def load_series(out_dir: str | Path, key: str) -> dict[str, np.ndarray]:
    """The recorded series of one point (the columns of ``thermo()``: step, time, order_parameter,
    order_parameter_y, drift_velocity, energies ...)."""
    import zipfile

    path = Path(out_dir) / POINTS_DIR / f"{key}.npz"
    if not path.is_file():
        raise ValueError(f"no series file {str(path)!r}")
    again = "delete it and its .json file, and run the sweep again to recompute the point"
    try:
        with path.open("rb") as fh:
            if fh.read(4) != b"PK\x03\x04":
                raise ValueError("not an .npz file")
        with np.load(path, allow_pickle=False) as z:
            series = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as err:
        why = "not an .npz file" if "allow_pickle" in str(err) else (getattr(err, "strerror", None) or err)
        raise ValueError(f"the series file {str(path)!r} is unreadable ({why}); {again}") from None
    missing = [k for k in SERIES_COLUMNS if k not in series]
    if missing:
        raise ValueError(f"the series file {str(path)!r} lacks the column(s) {missing}; {again}")
    lengths = {len(np.atleast_1d(series[k])) for k in SERIES_COLUMNS}
    if len(lengths) != 1 or 0 in lengths or any(series[k].dtype.kind not in "iuf" for k in SERIES_COLUMNS):
        raise ValueError(f"the series file {str(path)!r} has columns {list(SERIES_COLUMNS)} that are not numbers "
                         f"of one length >= 1; {again}")
    return series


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

