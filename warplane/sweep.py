"""Parameter sweeps over state points (V0, a_y/a_x, a_x, L, seed) and the phase diagram (paper Fig. 4).

A sweep configuration (TOML) has three tables::

    [params]                 # the base warplane.Params
    L = 20.0
    [sweep]                  # lists; every combination is a state point
    V0 = [1.0, 3.0, 5.0]
    friction_ratio = [0.2, 1.0]
    seeds = [0, 1]           # or n_seeds = 2; optional: L = [...], ax = [...]
    [run]
    t_end = 200.0            # or steps
    average_from = 100.0     # start of the time averages (default: half the run)

Each state point runs the paper's initial protocol and ``steps`` steps; Phi (eq. def-phi, strips
parallel to x), Phi_y and the drift velocity u_d are recorded every ``thermo_every`` steps from the
device reductions of ``thermo()``, averaged over t >= average_from and classified with
:func:`warplane.analysis.classify_features`.  Every point is written to ``DIR/points/<key>.json``
(scalars) and ``DIR/points/<key>.npz`` (the series) as soon as it is done, atomically; a restarted
sweep skips the points already written and continues a point or batch that was stopped mid-run from
its checkpoint (``DIR/checkpoints/``, written when stopped and every ``checkpoint_every`` steps).  On CPU each point is its own :class:`warplane.Simulation`;
on CUDA points of equal L run together as :class:`warplane.Ensemble` batches.  docs/cli.md lists
every key.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import numbers
import sys
import time
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from .config import RunConfig, _NAME_RE, check_run_limits, pop_steps, read_toml, tables_to_toml
from .params import Params

__all__ = ["SweepConfig", "SweepRun", "StatePoint", "run_sweep", "run_points", "load_results", "load_series",
           "load_failures", "failure_result", "FAILED_PHASE",
           "aggregate_seeds", "SWEEP_KEYS", "SWEEP_RUN_KEYS", "POINTS_DIR", "CONFIG_FILE", "CSV_FILE",
           "FIGURE_FILE"]

POINT_FORMAT = "warplane-sweep-point-1"
CONFIG_FILE = "sweep.toml"
POINTS_DIR = "points"
CSV_FILE = "phase_diagram.csv"
FIGURE_FILE = "phase_diagram.png"

TOP_KEYS = ("params", "sweep", "run")
SWEEP_KEYS = ("V0", "friction_ratio", "L", "ax", "seeds", "n_seeds")
SWEEP_RUN_KEYS = ("name", "steps", "t_end", "average_from", "thermo_every", "correlation_every", "device",
                  "precision", "replicas_per_batch", "workers", "skin", "checkpoint_every", "scheduler")
#: [run] keys that only say how the points are computed; they may change between a sweep and its resumption.
EXECUTION_KEYS = ("name", "device", "replicas_per_batch", "workers", "checkpoint_every", "scheduler")
#: The ``phase`` of a point whose simulation failed (a failure record, see :func:`failure_result`).
FAILED_PHASE = "failed"
CHECKPOINT_DIR = "checkpoints"


# ------------------------------------------------------------------------------------ configuration
@dataclass(frozen=True)
class SweepRun:
    """The ``[run]`` table of a sweep (``steps`` resolved from ``t_end``; ``average_from`` in time units)."""

    steps: int
    average_from: float
    thermo_every: int = 100
    name: str = "sweep"
    device: str = "cpu"
    precision: str = "auto"
    replicas_per_batch: int = 64
    skin: float = 0.4
    correlation_every: int = 0
    workers: int = 1
    checkpoint_every: int = 0
    scheduler: str = ""

    @property
    def sim_precision(self) -> str | None:
        return None if self.precision == "auto" else self.precision


@dataclass(frozen=True)
class StatePoint:
    """One state point of a sweep: its Params and the seed of the initial protocol."""

    params: Params
    seed: int

    @property
    def key(self) -> str:
        """File name stem, e.g. ``V0=4.0_ar=1.0_ax=1.0_L=20.0_seed=0`` (ar = a_y/a_x)."""
        p = self.params
        return (f"V0={float(p.V0)!r}_ar={float(p.friction_ratio)!r}_ax={float(p.ax)!r}_L={float(p.L)!r}"
                f"_seed={self.seed}")


def _number_list(key: str, value: Any, low: float, integer: bool = False) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"sweep key '{key}' must be a list, e.g. {key} = [1.0, 2.0], got {value!r}")
    if len(value) == 0:
        raise ValueError(f"sweep key '{key}' must be a non-empty list")
    out = []
    for v in value:
        if integer:
            ok = not isinstance(v, bool) and isinstance(v, numbers.Integral) and v >= low
        else:
            ok = (not isinstance(v, bool) and isinstance(v, numbers.Real) and math.isfinite(v) and v >= low)
        if not ok:
            kind = "integers" if integer else "finite numbers"
            raise ValueError(f"sweep key '{key}' must hold {kind} >= {low}, got {v!r} in {list(value)!r}")
        out.append(int(v) if integer else float(v))
    if len(set(out)) != len(out):
        raise ValueError(f"sweep key '{key}' has repeated values: {out!r}")
    return tuple(out)


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: base Params, the lists of the swept values and the run settings."""

    params: Params
    V0: tuple[float, ...]
    friction_ratio: tuple[float, ...]
    L: tuple[float, ...]
    ax: tuple[float, ...]
    seeds: tuple[int, ...]
    run: SweepRun
    warnings: tuple[str, ...] = ()

    # ---- construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], name: str | None = None) -> "SweepConfig":
        """Validate a parsed sweep TOML document (``name``: the default run name, e.g. the file's stem)."""
        if not isinstance(data, Mapping):
            raise ValueError(f"sweep configuration must be a table, got {type(data).__name__}")
        unknown = sorted(set(data) - set(TOP_KEYS))
        if unknown:
            raise ValueError(f"unknown top-level key(s) {unknown} in the sweep configuration; "
                             f"allowed tables: {list(TOP_KEYS)}")
        for table in TOP_KEYS:
            if not isinstance(data.get(table, {}), Mapping):
                raise ValueError(f"'{table}' must be a table ([{table}]), got {data[table]!r}")
        if "sweep" not in data:
            raise ValueError("the sweep configuration needs a [sweep] table with V0 = [...] and friction_ratio = [...]")
        sw, rt = dict(data["sweep"]), dict(data.get("run", {}))
        for table, keys, allowed in (("sweep", sw, SWEEP_KEYS), ("run", rt, SWEEP_RUN_KEYS)):
            unknown = sorted(set(keys) - set(allowed))
            if unknown:
                raise ValueError(f"unknown key(s) {unknown} in [{table}]; allowed: {list(allowed)}")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            base = Params.from_dict(data.get("params", {}))
        for key in ("V0", "friction_ratio"):
            if key not in sw:
                raise ValueError(f"[sweep] needs the list '{key}' (e.g. {key} = [1.0, 2.0])")
        V0 = _number_list("V0", sw["V0"], 0.0)
        fr = _number_list("friction_ratio", sw["friction_ratio"], 0.0)
        L = _number_list("L", sw["L"], 0.0) if "L" in sw else (float(base.L),)
        ax = _number_list("ax", sw["ax"], 0.0) if "ax" in sw else (float(base.ax),)
        if "seeds" in sw and "n_seeds" in sw:
            raise ValueError("[sweep] takes 'seeds' (a list) or 'n_seeds' (a count), not both")
        if "n_seeds" in sw:
            n = sw["n_seeds"]
            if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
                raise ValueError(f"sweep key 'n_seeds' must be an integer >= 1, got {n!r}")
            seeds = tuple(range(int(n)))
        else:
            seeds = _number_list("seeds", sw.get("seeds", [0]), 0, integer=True)
        for key, values in (("V0", V0), ("friction_ratio", fr), ("L", L), ("ax", ax)):
            for v in values:            # Params checks each value (range, N = density L^2 even ...)
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        base.replace(**{key: v})
                except ValueError as err:
                    raise ValueError(f"sweep key '{key}' value {v!r}: {err}") from None
        if name is not None and "name" not in rt:
            rt["name"] = name if _NAME_RE.match(name) else "sweep"
        steps = pop_steps(rt, base.dt)
        if steps < 1:
            raise ValueError(f"run key 'steps' must be >= 1 for a sweep, got {steps}")
        average_from = rt.pop("average_from", None)
        rpb = rt.pop("replicas_per_batch", 64)
        if isinstance(rpb, bool) or not isinstance(rpb, numbers.Integral) or rpb < 1:
            raise ValueError(f"run key 'replicas_per_batch' must be an integer >= 1, got {rpb!r}")
        corr_every = rt.pop("correlation_every", 0)
        ck_every = rt.pop("checkpoint_every", 0)
        workers = rt.pop("workers", 1)
        if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
            raise ValueError(f"run key 'workers' must be an integer >= 1, got {workers!r}")
        scheduler = rt.pop("scheduler", "")
        from .sweep_dask import parse_scheduler     # (needs no dask)

        parse_scheduler(scheduler, "run key 'scheduler'")
        # name, device, precision, skin, thermo_every: the checks of `warplane run`
        rc = RunConfig(steps=steps, **rt)
        # the skin's range and the box sizes Warp can hold, per box side (on CUDA: a whole batch)
        per_L = len(V0) * len(fr) * len(ax) * len(seeds)
        replicas = 1 if rc.device == "cpu" else min(int(rpb), per_L) if isinstance(rpb, numbers.Integral) else 1
        for value in L:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                p = base.replace(L=value)
            try:
                check_run_limits(p, rc.skin, replicas)
            except ValueError as err:
                raise ValueError(f"sweep key 'L' value {value!r}: {err}" if "'L'" in str(err) else str(err)) from None
        if steps % rc.thermo_every:
            raise ValueError(f"run key 'thermo_every' ({rc.thermo_every}) must divide the number of steps "
                             f"({steps}): the series are sampled at equal intervals up to the end")
        t_end = steps * base.dt
        if average_from is None:
            average_from = 0.5 * t_end
        if isinstance(average_from, bool) or not isinstance(average_from, numbers.Real) or not (
                0.0 <= average_from <= t_end):
            raise ValueError(f"run key 'average_from' must be a time in [0, t_end = {t_end:g}], got {average_from!r}")
        for key, every in (("correlation_every", corr_every), ("checkpoint_every", ck_every)):
            if (isinstance(every, bool) or not isinstance(every, numbers.Integral) or every < 0
                    or (every and every % rc.thermo_every)):
                raise ValueError(f"run key '{key}' must be 0 (off) or a positive multiple of thermo_every "
                                 f"({rc.thermo_every}), got {every!r}")
        run = SweepRun(steps=steps, average_from=float(average_from), thermo_every=rc.thermo_every, name=rc.name,
                       device=rc.device, precision=rc.precision, replicas_per_batch=int(rpb), skin=rc.skin,
                       correlation_every=int(corr_every), workers=int(workers), checkpoint_every=int(ck_every),
                       scheduler=scheduler.strip())
        return cls(base, V0, fr, L, ax, seeds, run, tuple(str(w.message) for w in caught))

    @classmethod
    def load(cls, path: str | Path) -> "SweepConfig":
        """Read and validate a sweep TOML file."""
        path = Path(path)
        data = read_toml(path)
        try:
            return cls.from_dict(data, name=path.stem)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None

    def replace_run(self, **changes: Any) -> "SweepConfig":
        return dataclasses.replace(self, run=dataclasses.replace(self.run, **changes))

    # ---- views
    def points(self) -> list[StatePoint]:
        """All state points, L slowest, then V0, friction_ratio, ax, seed."""
        out = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the large-dt warning was collected once
            for L, v, fr, ax, s in itertools.product(self.L, self.V0, self.friction_ratio, self.ax, self.seeds):
                out.append(StatePoint(self.params.replace(L=L, V0=v, friction_ratio=fr, ax=ax), s))
        return out

    def to_dict(self) -> dict[str, dict[str, Any]]:
        sweep = {"V0": list(self.V0), "friction_ratio": list(self.friction_ratio), "L": list(self.L),
                 "ax": list(self.ax), "seeds": list(self.seeds)}
        return {"params": self.params.to_dict(), "sweep": sweep, "run": dataclasses.asdict(self.run)}

    def to_toml(self) -> str:
        """TOML text that :meth:`load` reads back to an equal SweepConfig."""
        return tables_to_toml(self.to_dict(), "# warplane sweep configuration (see docs/cli.md)")

    def differences(self, other: "SweepConfig") -> list[str]:
        """'table.key: a -> b' for every result-defining key that differs (execution keys ignored)."""
        a, b = self.to_dict(), other.to_dict()
        out = []
        for table in TOP_KEYS:
            for key in sorted(set(a[table]) | set(b[table])):
                if table == "run" and key in EXECUTION_KEYS:
                    continue
                if a[table].get(key) != b[table].get(key):
                    out.append(f"[{table}] {key}: {a[table].get(key)!r} -> {b[table].get(key)!r}")
        return out


# ------------------------------------------------------------------------------------ running points
def _is_cpu(device: str) -> bool:
    return str(device).split(":")[0] == "cpu"


def _batches(points: Sequence[StatePoint], size: int) -> list[list[StatePoint]]:
    """Points grouped by L (equal N: one Ensemble), in their given order, cut into batches of <= size."""
    groups: dict[float, list[StatePoint]] = {}
    for pt in points:
        groups.setdefault(float(pt.params.L), []).append(pt)
    out = []
    for pts in groups.values():
        out.extend(pts[i:i + size] for i in range(0, len(pts), size))
    return out


def point_result(point: StatePoint, series: dict[str, np.ndarray], average_from: float, correlation=None) -> dict:
    """The stored scalars of one point: time averages over t >= average_from of Phi, Phi_y, u_d and the
    phase label of :func:`warplane.analysis.classify_features` (eq. def-phi; u_d = (1/N) sum s_i u_i).
    ``correlation``: a :class:`~warplane.analysis.VelocityCorrelation` of frames in the window (eq.
    correlation); its first zeros are stored and C_yy(x, 0)'s enters the classification.  A run whose
    flow stopped for good inside the window (``flow_stopped_at``) is labelled by the part after the
    stop, the state it ends in (:func:`warplane.analysis.steady_state_start`); the averages stay over
    the whole window."""
    from .analysis import classify_features, flow_stop_time, phase_features

    p = point.params
    start = math.ceil(average_from / p.dt - 1e-9)       # the first sample step of the window
    t_min = start * p.dt                                 # = that sample's time, bit for bit
    w = series["step"] >= start
    f = phase_features(series, p, t_min=t_min)
    cyy = {}
    if correlation is not None and correlation.n_frames:
        xc, yc, cell = correlation.zero_crossings(still=0.0)
        f = dataclasses.replace(f, correlation_x=xc, correlation_cell=cell)
        cyy = {"cyy_first_zero_x": None if math.isnan(xc) else xc, "cyy_first_zero_y": None if math.isnan(yc) else yc,
               "cyy_cell": cell, "cyy_frames": int(correlation.n_frames)}
    stop = float("nan")
    if p.V0 > 0:
        stop = flow_stop_time(series["time"], series["drift_velocity"], float(p.V0))
    label = f if not stop > t_min else phase_features(series, p, t_min=stop)
    ud = series["drift_velocity"][w]
    return {"format": POINT_FORMAT, "key": point.key, "V0": float(p.V0), "friction_ratio": float(p.friction_ratio),
            "ax": float(p.ax), "L": float(p.L), "N": int(p.N), "seed": int(point.seed), "params": p.to_dict(),
            "steps": int(series["step"][-1]), "t_end": float(series["time"][-1]), "average_from": float(t_min),
            "samples_averaged": int(w.sum()),
            "order_parameter": f.phi, "order_parameter_std": f.phi_std, "order_parameter_y": f.phi_y,
            "drift_velocity": float(ud.mean()), "drift_velocity_std": float(ud.std()),
            "flow": None if math.isnan(f.flow) else f.flow,
            "temperature_x": f.temperature_x, "temperature_y": f.temperature_y, **cyy,
            "flow_stopped_at": None if math.isnan(stop) else stop,
            "phase": classify_features(label)}


def failure_result(point: StatePoint, error: BaseException, settings: Mapping[str, Any] | None = None) -> dict:
    """The point file of a point whose simulation failed (a :class:`~warplane.SimulationError`):
    ``phase`` = ``"failed"``, ``error`` (the message) and ``error_step`` (the step it was detected at),
    no averages and no series file.  A sweep counts it as done (it is not computed again);
    :func:`load_results` leaves it out unless asked (``failed=True``)."""
    p = point.params
    settings = dict(settings or {})
    step = getattr(error, "step", None)
    return {"format": POINT_FORMAT, "key": point.key, "V0": float(p.V0), "friction_ratio": float(p.friction_ratio),
            "ax": float(p.ax), "L": float(p.L), "N": int(p.N), "seed": int(point.seed), "params": p.to_dict(),
            "steps": int(settings["steps"]) if "steps" in settings else None, "phase": FAILED_PHASE,
            "error": str(error), "error_step": None if step is None else int(step),
            "device": settings.get("device")}


def _checkpoint_path(checkpoint_dir: Path, batch: Sequence[StatePoint]) -> Path:
    """The checkpoint file of a batch: named by its first point and its size."""
    return Path(checkpoint_dir) / f"{batch[0].key}+{len(batch)}.npz"


def _batch_settings(batch, steps, thermo_every, average_from, correlation_every) -> dict:
    return {"keys": [pt.key for pt in batch], "steps": int(steps), "thermo_every": int(thermo_every),
            "average_from": float(average_from), "correlation_every": int(correlation_every)}


def _save_batch(path: Path, sim, settings: dict, rows: list, corrs: list) -> None:
    """Checkpoint a batch in flight: the simulation's exact state, the series so far, the C_yy sums."""
    from .io.checkpoint import save_checkpoint

    arrays = {f"series__{k}": np.array([np.atleast_1d(r[k]) for r in rows]) for k in rows[0]}
    for i, c in enumerate(corrs):
        arrays.update({f"corr{i}__{k}": v for k, v in c.state_dict().items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(sim, path, extra={"sweep_batch": settings, "replicas": len(corrs)}, arrays=arrays)


def _resume_batch(path: Path, device: str, settings: dict):
    """(sim, rows, corrs) of a batch checkpoint written with the same settings, or None."""
    from .analysis import VelocityCorrelation
    from .ensemble import Ensemble
    from .io.checkpoint import read_checkpoint
    from .simulation import Simulation

    if not path.is_file():
        return None
    try:
        state, extra = read_checkpoint(path)
    except ValueError as err:
        warnings.warn(f"ignoring the unreadable batch checkpoint {path}: {err}; its batch starts again",
                      RuntimeWarning, stacklevel=3)
        return None
    if extra.get("sweep_batch") != settings:
        warnings.warn(f"ignoring the batch checkpoint {path}: it was written for other settings; its batch starts "
                      "again", RuntimeWarning, stacklevel=3)
        return None
    arrays = extra["arrays"]
    cls = Ensemble if len(settings["keys"]) > 1 else Simulation
    sim = cls.from_state_dict(state, device=device)
    cols = {k[len("series__"):]: v for k, v in arrays.items() if k.startswith("series__")}
    n = len(next(iter(cols.values())))
    rows = [{k: v[j] for k, v in cols.items()} for j in range(n)]
    corrs = [VelocityCorrelation.from_state_dict({k.split("__", 1)[1]: v for k, v in arrays.items()
                                                  if k.startswith(f"corr{i}__")})
             for i in range(int(extra["replicas"]))]
    return sim, rows, corrs


def _run_batch(sim, batch, steps, thermo_every, average_from, rows, corrs, should_stop, progress,
               correlation_every, checkpoint_every, save) -> bool:
    """Run a batch to ``steps`` through the simulation's run loop, its periodic work attached in this
    order: the thermo row, the C_yy frame, progress, the checkpoint (``save()``), the last two at
    steps that are multiples of thermo_every as well.  ``should_stop()`` is polled at the start and
    after every event; returns True if it stopped the batch before ``steps``."""
    from .triggers import Periodic

    def record(s) -> None:
        rows.append(s.thermo())

    def frame(s) -> None:
        if s.time >= average_from - 1e-12:
            for c, snap in zip(corrs, s.snapshots() if len(batch) > 1 else [s.snapshot()]):
                c.accumulate(snap)

    def advance(s) -> None:
        progress.update(len(batch) * thermo_every)

    def checkpoint(s) -> None:
        if s.step < steps:
            save()

    ops = [(record, thermo_every)]
    if correlation_every:
        ops.append((frame, math.lcm(thermo_every, correlation_every)))
    if progress is not None:
        ops.append((advance, thermo_every))
    if checkpoint_every:
        ops.append((checkpoint, math.lcm(thermo_every, checkpoint_every)))
    if should_stop is not None and should_stop():
        return True
    for op, k in ops:
        sim.attach(op, Periodic(k))
    try:
        sim.run(steps - sim.step, until=should_stop)
    finally:
        for op, _ in ops:
            sim.detach(op)
    return sim.step < steps


def run_points(points: Sequence[StatePoint], device: str, steps: int, thermo_every: int, average_from: float,
               precision: str | None = None, skin: float = 0.4, replicas_per_batch: int = 1,
               on_done: Callable[[dict, dict], None] | None = None,
               should_stop: Callable[[], bool] | None = None, progress=None,
               correlation_every: int = 0, checkpoint_dir: str | Path | None = None,
               checkpoint_every: int = 0) -> list[dict]:
    """Run state points on ``device`` and return their results (see :func:`point_result`).

    Points of equal L are run ``replicas_per_batch`` at a time: a batch of one is a
    :class:`~warplane.Simulation`, a larger one an :class:`~warplane.Ensemble` (a replica follows the
    trajectory of its system run alone).  ``on_done(result, series)`` is called for each point of a
    batch when the batch ends; ``should_stop()`` is polled every ``thermo_every`` steps (True: return
    the results so far); ``progress`` gets ``update(point_steps)``.
    ``correlation_every`` > 0: every that many steps at t >= average_from, each point's snapshot is
    added to its C_yy (2 sigma cells; one host copy of the batch's state per frame).
    ``checkpoint_dir``: the batch in flight is checkpointed there (exact state, series, C_yy sums)
    when ``should_stop()`` turns true and, with ``checkpoint_every`` > 0, every that many steps; a
    later call continues it from there bit for bit.  Without it an unfinished batch is dropped.
    """
    from .analysis import VelocityCorrelation
    from .ensemble import Ensemble
    from .simulation import ProtocolInterrupted, Simulation, SimulationError
    from ._warp import device_name

    if isinstance(replicas_per_batch, bool) or not isinstance(replicas_per_batch, int) or replicas_per_batch < 1:
        raise ValueError(f"replicas_per_batch must be an integer >= 1, got {replicas_per_batch!r}")
    if steps % thermo_every:
        raise ValueError(f"thermo_every ({thermo_every}) must divide steps ({steps})")
    results = []
    for batch in _batches(points, replicas_per_batch):
        t0 = time.perf_counter()
        ck = None if checkpoint_dir is None else _checkpoint_path(Path(checkpoint_dir), batch)
        settings = _batch_settings(batch, steps, thermo_every, average_from, correlation_every)
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=r"dt = .* is large", category=RuntimeWarning)
                resumed = None if ck is None else _resume_batch(ck, device, settings)
                if resumed is not None:
                    sim, rows, corrs = resumed
                    if progress is not None:
                        progress.update(len(batch) * sim.step)
                elif len(batch) == 1:
                    sim = Simulation(batch[0].params, device=device, seed=batch[0].seed, precision=precision,
                                     skin=skin, should_stop=should_stop)
                else:
                    sim = Ensemble([pt.params for pt in batch], seeds=[pt.seed for pt in batch], device=device,
                                   precision=precision, skin=skin, should_stop=should_stop)
            if resumed is None:
                rows = [sim.thermo()]
                corrs = [VelocityCorrelation(cell_size=2.0) for _ in batch]
            if sim.step < steps and _run_batch(sim, batch, steps, thermo_every, average_from, rows, corrs,
                                               should_stop, progress, correlation_every,
                                               checkpoint_every if ck is not None else 0,
                                               lambda: _save_batch(ck, sim, settings, rows, corrs)):
                if ck is not None:
                    _save_batch(ck, sim, settings, rows, corrs)
                return results
        except ProtocolInterrupted:     # stopped in the initial protocol: nothing to checkpoint yet
            return results
        except SimulationError as err:
            names = ", ".join(pt.key for pt in batch)
            raise SimulationError(f"state point(s) {names}: {err}", err.step) from None
        wall = time.perf_counter() - t0
        card = device_name(sim.device)     # which card: point files of several machines can be told apart
        cols = {k: np.array([np.atleast_1d(r[k]) for r in rows]) for k in rows[0]}   # (samples, R)
        for i, pt in enumerate(batch):
            series = {k: v[:, i if v.shape[1] > 1 else 0] for k, v in cols.items()}  # time, step: shared
            series["step"] = series["step"].astype(np.int64)
            res = point_result(pt, series, average_from, corrs[i] if correlation_every else None)
            res.update(device=sim.device, device_name=card, precision=sim.precision,
                       replicas_in_batch=len(batch), batch_wall_seconds=wall)
            results.append(res)
            if on_done is not None:
                on_done(res, series)
        if ck is not None:
            ck.unlink(missing_ok=True)
    return results


# ------------------------------------------------------------------------------------ the sweep directory
def _write_point(points_dir: Path, result: dict, series: dict) -> None:
    """The series (.npz) first, then the scalars (.json): a .json file marks a finished point."""
    from .io.atomic import atomic_write

    with atomic_write(points_dir / f"{result['key']}.npz", "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in series.items()})
    _write_point_scalars(points_dir, result)


def _write_point_scalars(points_dir: Path, result: dict) -> None:
    from .io.atomic import atomic_write_text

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
    from .io.atomic import atomic_write_text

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
    from .io.atomic import leftover_temporaries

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


def _ignore_sigint() -> None:
    """Worker initialiser: Ctrl-C reaches the whole process group; only the parent handles it."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_one_point(args):
    point, rc, kwargs = args
    out = []
    run_points([point], "cpu", rc.steps, rc.thermo_every, rc.average_from,
               on_done=lambda res, ser: out.append((res, ser)), **kwargs)
    return out[0]


def _run_points_in_processes(todo, rc, kwargs, on_done, should_stop, bar) -> None:
    """CPU points in ``rc.workers`` processes (Warp's CPU backend runs a kernel on one core); each
    point runs exactly as in :func:`run_points`, so its result is the same bit for bit.  Results are
    written by this process as they arrive; when ``should_stop()`` turns true the workers are
    terminated and their unfinished points dropped (a restart computes them)."""
    import multiprocessing as mp

    from .params import Params
    from .simulation import Simulation

    # compile the kernels once here, so that the workers load them from Warp's cache
    Simulation(Params(L=10.0, init_steps=0), precision=kwargs["precision"]).run(1)
    ctx = mp.get_context("spawn")
    # The workers need only warplane: keep them from re-running the caller's main script (a script
    # without an `if __name__ == "__main__":` guard would otherwise start the sweep again in each).
    main = sys.modules["__main__"]
    hidden = {k: main.__dict__.pop(k) for k in ("__file__",) if k in main.__dict__}
    spec, main.__spec__ = getattr(main, "__spec__", None), None
    try:
        pool = ctx.Pool(min(rc.workers, len(todo)), initializer=_ignore_sigint)
    finally:
        main.__dict__.update(hidden)
        main.__spec__ = spec
    try:
        pending = pool.imap_unordered(_run_one_point, [(pt, rc, kwargs) for pt in todo])
        for _ in todo:
            while True:
                if should_stop is not None and should_stop():
                    return
                try:
                    res, ser = pending.next(timeout=0.2)
                    break
                except mp.TimeoutError:
                    continue
            on_done(res, ser)
            bar.update(rc.steps)
    finally:
        pool.terminate()
        pool.join()


def run_sweep(config: SweepConfig, out_dir: str | Path, device: str | None = None, progress: bool = True,
              overwrite: bool = False, resume: bool = False, on_point: Callable[[dict], None] | None = None,
              should_stop: Callable[[], bool] | None = None, client=None) -> dict:
    """Run every state point of ``config`` not yet stored in ``out_dir``; each result is written as
    soon as it is done.  ``device`` overrides ``[run] device``.  On CPU the points run one by one
    (one Simulation each); on CUDA points of equal L run in Ensemble batches of
    ``replicas_per_batch``.  ``on_point(result)`` is called after each point is written.

    ``client`` (a :class:`distributed.Client`), or ``[run] scheduler``, sends the points to a Dask
    cluster as tasks (:mod:`warplane.sweep_dask`; a point a task on the CPU, a batch a task on CUDA);
    this process writes the same point files as they come back.  There a point whose simulation fails
    is recorded as failed (:func:`failure_result`) and the sweep goes on; a task lost otherwise (its
    workers died: KilledWorker) leaves its points undone, listed in ``"lost"``.  Without a scheduler a
    :class:`~warplane.SimulationError` stops the sweep (it is raised).
    Returns {"computed": [keys], "skipped": [keys], "failed": [keys], "lost": {key: why},
    "interrupted": bool, "out": Path, "total", "wall_seconds"}.
    """
    from tqdm import tqdm

    from .sweep_dask import parse_scheduler

    if not isinstance(config, SweepConfig):
        raise ValueError(f"config must be a SweepConfig, got {type(config).__name__}")
    if device is not None:
        config = config.replace_run(device=device)
    rc = config.run
    spec = parse_scheduler(rc.scheduler, "run key 'scheduler'")
    out = prepare_directory(config, out_dir, overwrite=overwrite, resume=resume)
    done = finished_keys(out)
    points = config.points()
    todo = [pt for pt in points if pt.key not in done]
    batch = 1 if _is_cpu(rc.device) else rc.replicas_per_batch
    computed: list[str] = []
    failed: list[str] = []
    lost: dict[str, str] = {}

    def on_done(result: dict, series: dict) -> None:
        _write_point(out / POINTS_DIR, result, series)
        computed.append(result["key"])
        if on_point is not None:
            on_point(result)

    def on_failed(record: dict) -> None:
        _write_point_scalars(out / POINTS_DIR, record)
        failed.append(record["key"])
        if on_point is not None:
            on_point(record)

    on_dask = (client is not None or spec is not None) and bool(todo)
    t0 = time.perf_counter()
    bar = tqdm(total=len(todo) * rc.steps, unit="step", disable=not progress or not todo or on_dask,
               dynamic_ncols=True,
               desc=f"{rc.name} ({len(todo)} of {len(points)} points)", mininterval=0.5, smoothing=0.1)
    kwargs = dict(precision=rc.sim_precision, skin=rc.skin, correlation_every=rc.correlation_every,
                  checkpoint_dir=out / CHECKPOINT_DIR, checkpoint_every=rc.checkpoint_every)
    try:
        if on_dask:
            from contextlib import nullcontext

            from .sweep_dask import connect, run_on_dask

            with nullcontext(client) if client is not None else connect(spec, rc.device, "run key 'scheduler'") as c:
                lost = run_on_dask(c, todo, rc, out, on_done, on_failed, should_stop=should_stop, progress=progress,
                                   checkpoint_dir=out / CHECKPOINT_DIR,
                                   label=f"{rc.name} ({len(todo)} of {len(points)} points)")["lost"]
        elif _is_cpu(rc.device) and rc.workers > 1 and len(todo) > 1:
            _run_points_in_processes(todo, rc, kwargs, on_done, should_stop, bar)
        else:
            run_points(todo, rc.device, rc.steps, rc.thermo_every, rc.average_from, replicas_per_batch=batch,
                       on_done=on_done, should_stop=should_stop, progress=bar, **kwargs)
    finally:
        bar.close()
    if len(computed) + len(failed) == len(todo):   # all done: checkpoints of batches cut differently are stale
        for f in (out / CHECKPOINT_DIR).glob("*.npz"):
            f.unlink()
    return {"computed": computed, "skipped": [pt.key for pt in points if pt.key in done], "failed": failed,
            "lost": lost, "interrupted": len(computed) + len(failed) + len(lost) < len(todo), "out": out,
            "total": len(points),
            "wall_seconds": time.perf_counter() - t0}


# ------------------------------------------------------------------------------------ reading results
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


def relabel_points(out_dir: str | Path) -> list[tuple[str, str, str]]:
    """Recompute every finished point's stored scalars (phase label, flow_stopped_at, averages) from its
    series file and stored C_yy zeros with this version's :func:`point_result` (run details such as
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
        point = StatePoint(Params.from_dict(r["params"]), int(r["seed"]))
        new = {**r, **point_result(point, load_series(out, r["key"]), r["average_from"], corr)}
        if new != r:
            _write_point_scalars(out / POINTS_DIR, new)
            changed.append((r["key"], r["phase"], new["phase"]))
    return changed


def aggregate_seeds(results: Iterable[dict]) -> list[dict]:
    """One row per (V0, friction_ratio, ax, L): Phi, Phi_y, u_d averaged over the seeds; ``phase`` is
    the label most of the seeds got (ties: the first in warplane.analysis.PHASES order), ``phases``
    all labels, ``n_seeds`` how many seeds were averaged."""
    from .analysis import PHASES

    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["V0"], r["friction_ratio"], r["ax"], r["L"]), []).append(r)
    rows = []
    for (v, fr, ax, L), rs in groups.items():
        labels = [r["phase"] for r in rs]
        count = Counter(labels)
        top = max(count.values())
        phase = next(p for p in PHASES if count.get(p) == top) if set(labels) <= set(PHASES) else labels[0]
        rows.append({"V0": v, "friction_ratio": fr, "ax": ax, "L": L, "seed": ";".join(str(r["seed"]) for r in rs),
                     "n_seeds": len(rs),
                     "order_parameter": float(np.mean([r["order_parameter"] for r in rs])),
                     "order_parameter_y": float(np.mean([r["order_parameter_y"] for r in rs])),
                     "drift_velocity": float(np.mean([r["drift_velocity"] for r in rs])),
                     "phase": phase, "phases": ";".join(labels)})
    return rows


def figure_phase(phase: str) -> str:
    """The label of :func:`warplane.render.figure_phase_diagram`: 'no-flow', 'jammed' or 'flow'."""
    return phase if phase in ("no-flow", "jammed") else "flow"


CSV_COLUMNS = ("V0", "friction_ratio", "ax", "L", "seed", "n_seeds", "order_parameter", "order_parameter_y",
               "drift_velocity", "phase", "phases")


def read_phase_csv(path: str | Path) -> list[dict]:
    """phase_diagram.csv as a list of dicts (numbers as float / int, ``seed`` and ``phases`` as text)."""
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in ("V0", "friction_ratio", "ax", "L", "order_parameter", "order_parameter_y", "drift_velocity"):
            r[k] = float(r[k])
        r["n_seeds"] = int(r["n_seeds"])
    return rows


def write_phase_diagram(out_dir: str | Path, output: str | Path | None = None, title: str | None = None) -> dict:
    """``DIR/phase_diagram.csv`` (one row per state point, seeds averaged, see :func:`aggregate_seeds`)
    and Fig. 4 (:func:`warplane.render.figure_phase_diagram`: Phi in four bins, own markers for no-flow
    and jammed) as PNG or PDF (default ``DIR/phase_diagram.png``; one file per (L, a_x) when the sweep
    has several, named ``<stem>_L=<L>_ax=<ax><suffix>``).  Returns {"csv", "figures", "points",
    "rows", "expected"}."""
    import csv

    from .io.atomic import atomic_write
    from .render import figure_phase_diagram, save_figure

    out = Path(out_dir)
    results = load_results(out)
    failures = load_failures(out)
    if failures:
        warnings.warn(f"{len(failures)} state point(s) failed and are left out of the phase diagram: "
                      + "; ".join(f"{r['key']}: {r['error']}" for r in failures[:3])
                      + (" ..." if len(failures) > 3 else ""), RuntimeWarning, stacklevel=2)
    if not results:
        raise ValueError(f"{str(out)!r} has no finished state points yet ({POINTS_DIR}/*.json)")
    output = Path(output) if output is not None else out / FIGURE_FILE
    if output.suffix.lower() not in (".png", ".pdf"):
        raise ValueError(f"--output must end in .png or .pdf, got {str(output)!r}")
    rows = aggregate_seeds(results)
    with atomic_write(out / CSV_FILE, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow([repr(r[k]) if isinstance(r[k], float) else str(r[k]) for k in CSV_COLUMNS])
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["L"], r["ax"]), []).append(r)
    figures = []
    for (L, ax), rs in groups.items():
        path = output if len(groups) == 1 else output.with_name(f"{output.stem}_L={L!r}_ax={ax!r}{output.suffix}")
        seeds = max(r["n_seeds"] for r in rs)
        label = title or (f"L = {L:g}, $a_x$ = {ax:g}" + (f", mean of {seeds} seeds" if seeds > 1 else ""))
        fig = figure_phase_diagram([r["V0"] for r in rs], [r["friction_ratio"] for r in rs],
                                   [r["order_parameter"] for r in rs],
                                   phase=[figure_phase(r["phase"]) for r in rs], title=label)
        figures.append(save_figure(fig, path))
    expected = None
    if (out / CONFIG_FILE).is_file():
        expected = len(SweepConfig.load(out / CONFIG_FILE).points()) - len(failures)   # failed: not drawn
    return {"csv": out / CSV_FILE, "figures": figures, "points": len(results), "failed": len(failures),
            "rows": len(rows),
            "expected": expected, "max_seeds": max(r["n_seeds"] for r in rows)}
