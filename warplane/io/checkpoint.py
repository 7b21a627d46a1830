"""Exact checkpoints: :meth:`warplane.Simulation.state_dict` in an ``.npz`` file, written atomically.

File layout (numpy ``.npz``, no pickles):

* every array entry of the state dict (``x``, ``vh``, ``image``, ``species``) as an array;
* ``meta``: a JSON string with the checkpoint format version, the warplane version, the non-array
  entries of the state dict (params, seeds, precision, skin, step, ...) and an optional ``extra``
  mapping given by the caller (the command line keeps its run bookkeeping there);
* ``extra__<name>``: optional arrays given by the caller (a sweep keeps its batch's series there),
  returned in the extra mapping under ``"arrays"``.

Loading it with :func:`load_checkpoint` on the same kind of device continues the run bit for bit
(checked on CPU).
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .atomic import atomic_write

__all__ = ["CHECKPOINT_FORMAT", "save_checkpoint", "load_checkpoint", "read_checkpoint"]

#: Version tag stored in every checkpoint; files with another tag are refused.
CHECKPOINT_FORMAT = "warplane-checkpoint-1"


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def _write_npz(fh, arrays: Mapping[str, np.ndarray]) -> None:
    np.savez(fh, **arrays)


EXTRA_PREFIX = "extra__"


def save_checkpoint(sim, path: str | os.PathLike, extra: Mapping[str, Any] | None = None,
                    arrays: Mapping[str, np.ndarray] | None = None, replica: int | None = None) -> Path:
    """Write ``sim.state_dict()`` (+ ``extra``, + named ``arrays``) atomically to ``path``.

    ``sim``: a :class:`~warplane.Simulation`, or an :class:`~warplane.Ensemble` -- all its replicas
    (restored by :func:`load_checkpoint` as an Ensemble), or with ``replica=r`` that replica alone
    (restored as a Simulation that continues it bit for bit).

    On any error (disk full, ...) the previous file at ``path`` is left intact and the error is
    re-raised as :class:`OSError` naming the file.

    Parameters
    ----------
    sim : Simulation or Ensemble
        The simulation (anything with a ``state_dict()`` method); an Ensemble saves all its
        replicas, or the one given by ``replica``.
    path : str or os.PathLike
        The ``.npz`` file to write (replaced atomically).
    extra : Mapping[str, Any] or None, default None
        JSON-serialisable mapping stored in the file's ``meta`` (else ``ValueError``); returned by
        :func:`read_checkpoint`.
    arrays : Mapping[str, numpy.ndarray] or None, default None
        Named arrays stored as ``extra__<name>``; returned under ``extra["arrays"]``.
    replica : int or None, default None
        With an Ensemble: save this replica alone, as the state of one system.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from .. import __version__

    path = Path(path)
    if replica is None:
        state = sim.state_dict()
    else:
        from ..face import one_replica

        engine, r = one_replica(sim, replica, "save_checkpoint")
        state = engine.state_dict(replica=r)
    entries = {k: np.asarray(v) for k, v in state.items() if isinstance(v, np.ndarray)}
    scalars = {k: _jsonable(v) for k, v in state.items() if not isinstance(v, np.ndarray)}
    meta = {"checkpoint_format": CHECKPOINT_FORMAT, "warplane_version": __version__,
            "state": scalars, "extra": _jsonable(dict(extra or {}))}
    try:
        meta_text = json.dumps(meta)
    except TypeError as err:
        raise ValueError(f"checkpoint 'extra' must be JSON-serialisable: {err}") from None
    if "meta" in entries:
        raise ValueError("state dict may not contain an array named 'meta'")
    entries["meta"] = np.array(meta_text)
    for name, value in dict(arrays or {}).items():
        entries[EXTRA_PREFIX + str(name)] = np.asarray(value)
    try:
        with atomic_write(path, "wb") as fh:
            _write_npz(fh, entries)
    except OSError as err:
        raise OSError(err.errno, f"could not write checkpoint {str(path)!r} "
                                 f"(the previous checkpoint is left intact): {err.strerror or err}") from err
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict, dict]:
    """Read a checkpoint without building a simulation.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`save_checkpoint`.  A missing file, a file that is not a warplane
        checkpoint, one of another :data:`CHECKPOINT_FORMAT` or one holding what this program never
        writes (a step < 0; positions or velocities of another dtype than its precision, not
        finite, or positions more than one box length outside the box) raises ``ValueError``
        naming the file and the field.

    Returns
    -------
    state : dict
        The state dict for :meth:`warplane.Simulation.from_state_dict`.
    extra : dict
        The caller's extra mapping, with its arrays, if any, under ``extra["arrays"]``.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint {str(path)!r} does not exist")
    with path.open("rb") as fh:
        if fh.read(4) != b"PK\x03\x04":
            raise ValueError(f"{str(path)!r} is not a readable warplane checkpoint (not an .npz file)")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "meta" not in data.files:
                raise ValueError(f"{str(path)!r} is not a warplane checkpoint (no 'meta' entry)")
            meta = json.loads(str(data["meta"][()]))
            arrays = {k: data[k].copy() for k in data.files if k != "meta" and not k.startswith(EXTRA_PREFIX)}
            extra_arrays = {k[len(EXTRA_PREFIX):]: data[k].copy() for k in data.files if k.startswith(EXTRA_PREFIX)}
    except RecursionError:
        raise ValueError(f"{str(path)!r} is not a readable warplane checkpoint: its 'meta' entry is nested "
                         f"too deeply") from None
    except (zipfile.BadZipFile, EOFError, json.JSONDecodeError, KeyError, ValueError) as err:
        if isinstance(err, ValueError) and "warplane checkpoint" in str(err):
            raise
        raise ValueError(f"{str(path)!r} is not a readable warplane checkpoint: {err}") from None
    if not isinstance(meta, dict) or meta.get("checkpoint_format") != CHECKPOINT_FORMAT:
        found = meta.get("checkpoint_format") if isinstance(meta, dict) else None
        raise ValueError(f"{str(path)!r}: checkpoint format {found!r:.60} is not "
                         f"supported (expected {CHECKPOINT_FORMAT!r})")
    if not isinstance(meta.get("state"), dict) or not isinstance(meta.get("extra") or {}, dict):
        raise ValueError(f"{str(path)!r} is not a readable warplane checkpoint: its 'meta' entry has no "
                         f"'state' table")
    state = dict(meta["state"])
    state.update(arrays)
    _check_state(path, state)
    extra = dict(meta.get("extra") or {})
    if extra_arrays:
        extra["arrays"] = extra_arrays
    return state, extra


def _check_state(path: Path, state: dict) -> None:
    """Refuse what a checkpoint of this program can never hold, naming the file and the field: a
    step that is not an integer >= 0, params that are not valid :class:`~warplane.Params`, a
    precision other than float32 / float64, positions or velocities of another dtype than that
    precision, of another particle number than the params give, not finite, or positions more than
    one box length outside the box [0, L)."""
    from ..params import Params

    def bad(field: str, why: str) -> ValueError:
        return ValueError(f"{str(path)!r}: the checkpoint's {field!r} {why}; it is not a checkpoint this "
                          f"program writes (was it changed?)")

    step = state.get("step")
    if isinstance(step, bool) or not isinstance(step, int) or step < 0:
        raise bad("step", f"must be an integer >= 0, got {step!r:.60}")
    precision = state.get("precision")
    if precision not in ("float32", "float64"):
        raise bad("precision", f"must be 'float32' or 'float64', got {precision!r:.60}")
    plist = state.get("params")
    if not isinstance(plist, list) or not plist or not all(isinstance(p, dict) for p in plist):
        raise bad("params", "must be a non-empty list of parameter tables")
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            params = [Params.from_dict(p) for p in plist]
    except (ValueError, TypeError) as err:
        raise bad("params", f"are not valid ({err})") from None
    n = sum(p.N for p in params)
    for field in ("x", "vh") + (("x_build",) if "x_build" in state else ()):
        a = state.get(field)
        if not isinstance(a, np.ndarray):
            raise bad(field, "is missing")
        if a.dtype != np.dtype(precision):
            raise bad(field, f"has dtype {a.dtype}, not the run's precision {precision}")
        if a.ndim != 2 or a.shape[0] != n or a.shape[1] not in (2, 3):
            raise bad(field, f"has shape {a.shape}, expected ({n}, 2 or 3) for N = {n} particles")
        if not np.isfinite(a).all():
            raise bad(field, "holds values that are not finite (NaN or infinity)")
    start = 0
    for r, p in enumerate(params):
        xy = state["x"][start:start + p.N, :2]
        start += p.N
        if (xy < -p.L).any() or (xy >= 2.0 * p.L).any():
            where = f" of replica {r}" if len(params) > 1 else ""
            raise bad("x", f"holds positions{where} beyond one box length outside the box [0, L = {p.L:g}) "
                           f"(from {xy.min():g} to {xy.max():g})")


def load_checkpoint(path: str | os.PathLike, device: str = "cpu"):
    """Rebuild the :class:`warplane.Simulation` saved by :func:`save_checkpoint` (an
    :class:`warplane.Ensemble` for a checkpoint of several replicas).

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`save_checkpoint` (see :func:`read_checkpoint`).
    device : str, default "cpu"
        Warp device to run on ("cpu", "cuda", "cuda:0", ...).  On the same kind of device the run
        continues bit for bit.

    Returns
    -------
    Simulation or Ensemble
    """
    from ..ensemble import Ensemble
    from ..simulation import Simulation

    state, _ = read_checkpoint(path)
    cls = Ensemble if len(state.get("params", ())) > 1 else Simulation
    return cls.from_state_dict(state, device=device)
