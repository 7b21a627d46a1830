"""Running the points of a sweep: in this process (:func:`run_points`, Simulation or Ensemble batches),
in worker processes (CPU, ``[run] workers``) or on Dask (:mod:`warplane.sweep.dask_runner`), and
:func:`run_sweep`, which runs the points a sweep directory does not hold yet.

On CPU each point is its own :class:`warplane.Simulation`; on CUDA points of equal L run together as
:class:`warplane.Ensemble` batches (a replica follows the trajectory of its system run alone).  A
point or batch stopped mid-run is checkpointed in ``DIR/checkpoints/`` (when stopped and every
``checkpoint_every`` steps) and continued from there bit for bit.  Each point starts from the seed
:attr:`StatePoint.run_seed <warplane.sweep.StatePoint.run_seed>` (``[sweep] seed_mode``), the same
in every one of these ways of running it.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .config import StatePoint, SweepRun
from .results import point_result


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


@dataclass(frozen=True)
class BatchSettings:
    """How :func:`run_points` computes its points: what decides their results and where their batches
    are checkpointed (the sweep's ``[run]`` settings, :meth:`from_run`).

    Parameters
    ----------
    device : str
        Warp device, e.g. "cpu" or "cuda:0".
    steps : int
        Steps of each point after the initial protocol; a multiple of ``thermo_every``.
    thermo_every : int
        Steps between the samples of the series (``thermo()`` rows).
    average_from : float
        Start of the time averages, in sqrt(m sigma^2 / epsilon).
    precision : str or None, default None
        "float64", "float32" or None (the device's default).
    skin : float, default 0.4
        Verlet-list skin, in sigma.
    replicas_per_batch : int, default 1
        Points of equal L run together as one Ensemble; >= 1.
    correlation_every : int, default 0
        > 0: every that many steps at t >= average_from each point's snapshot is added to its C_yy.
    checkpoint_dir : str, Path or None, default None
        Where the batch in flight is checkpointed (None: an unfinished batch is dropped).
    checkpoint_every : int, default 0
        > 0 (with ``checkpoint_dir``): steps between checkpoints of the batch in flight.
    sort_every : int or None, default None
        Steps between spatial sorts of the particles (``Engine(sort_every=...)``; 0: off, None: the
        plan's); it changes no trajectory, only the speed.
    demixing_every : int, default 0
        > 0: every that many steps at t >= average_from each point's snapshot is added to its
        :class:`~warplane.analysis.SpeciesDemixing` (the first-shell demixing psi, stored as
        ``species_demixing*``); 0: off.
    """

    device: str
    steps: int
    thermo_every: int
    average_from: float
    precision: str | None = None
    skin: float = 0.4
    replicas_per_batch: int = 1
    correlation_every: int = 0
    checkpoint_dir: str | Path | None = None
    checkpoint_every: int = 0
    sort_every: int | None = None
    demixing_every: int = 0

    def __post_init__(self) -> None:
        rpb = self.replicas_per_batch
        if isinstance(rpb, bool) or not isinstance(rpb, int) or rpb < 1:
            raise ValueError(f"replicas_per_batch must be an integer >= 1, got {rpb!r}")
        if self.steps % self.thermo_every:
            raise ValueError(f"thermo_every ({self.thermo_every}) must divide steps ({self.steps})")

    @classmethod
    def from_run(cls, run: SweepRun, checkpoint_dir: str | Path | None = None) -> "BatchSettings":
        """The settings of a sweep's ``[run]`` table: batches of ``replicas_per_batch`` on CUDA, of one
        point on the CPU.

        Parameters
        ----------
        run : SweepRun
            The sweep's run settings.
        checkpoint_dir : str, Path or None, default None
            Where batches are checkpointed (``DIR/checkpoints``).
        """
        return cls(run.device, run.steps, run.thermo_every, run.average_from, precision=run.sim_precision,
                   skin=run.skin, replicas_per_batch=1 if _is_cpu(run.device) else run.replicas_per_batch,
                   correlation_every=run.correlation_every, checkpoint_dir=checkpoint_dir,
                   checkpoint_every=run.checkpoint_every, sort_every=run.sort_every,
                   demixing_every=run.demixing_every)


def _checkpoint_path(checkpoint_dir: Path, batch: Sequence[StatePoint]) -> Path:
    """The checkpoint file of a batch: named by its first point and its size."""
    return Path(checkpoint_dir) / f"{batch[0].key}+{len(batch)}.npz"


def _batch_settings(batch: Sequence[StatePoint], settings: BatchSettings) -> dict:
    """What a batch checkpoint must have been written with to be continued (the derived seeds too,
    for points of ``seed_mode = "per_point"``)."""
    out = {"keys": [pt.key for pt in batch], "steps": int(settings.steps), "thermo_every": int(settings.thermo_every),
           "average_from": float(settings.average_from), "correlation_every": int(settings.correlation_every)}
    if any(pt.seed_mode != "shared" for pt in batch):
        out["run_seeds"] = [pt.run_seed for pt in batch]
    if settings.demixing_every:
        out["demixing_every"] = int(settings.demixing_every)
    return out


def _save_batch(path: Path, sim, settings: dict, rows: list, corrs: list, cohs: list, dmxs: list) -> None:
    """Checkpoint a batch in flight: the simulation's exact state, the series so far, the C_yy,
    transverse-coherence and demixing sums."""
    from ..io.checkpoint import save_checkpoint

    arrays = {f"series__{k}": np.array([np.atleast_1d(r[k]) for r in rows]) for k in rows[0]}
    for i, c in enumerate(corrs):
        arrays.update({f"corr{i}__{k}": v for k, v in c.state_dict().items()})
    for i, c in enumerate(cohs):
        arrays.update({f"coh{i}__{k}": v for k, v in c.state_dict().items() if v is not None})
    for i, d in enumerate(dmxs):
        arrays.update({f"dmx{i}__{k}": v for k, v in d.state_dict().items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(sim, path, extra={"sweep_batch": settings, "replicas": len(corrs)}, arrays=arrays)


def _resume_batch(path: Path, device: str, settings: dict):
    """(sim, rows, corrs, cohs, dmxs) of a batch checkpoint written with the same settings, or None (a
    checkpoint written before the transverse coherence was recorded continues with empty ones: their
    ``frames`` then count the frames after the checkpoint only)."""
    from ..analysis import SpeciesDemixing, TransverseCoherence, VelocityCorrelation
    from ..ensemble import Ensemble
    from ..io.checkpoint import read_checkpoint
    from ..simulation import Simulation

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
    cohs = []
    for i in range(int(extra["replicas"])):
        st = {k.split("__", 1)[1]: v for k, v in arrays.items() if k.startswith(f"coh{i}__")}
        cohs.append(TransverseCoherence.from_state_dict(st) if st else TransverseCoherence(cell_size=2.0))
    dmxs = []
    for i in range(int(extra["replicas"])):
        st = {k.split("__", 1)[1]: v for k, v in arrays.items() if k.startswith(f"dmx{i}__")}
        dmxs.append(SpeciesDemixing.from_state_dict(st) if st else SpeciesDemixing())
    return sim, rows, corrs, cohs, dmxs


def _run_batch(sim, batch, settings: BatchSettings, rows, corrs, cohs, dmxs, should_stop, progress, save) -> bool:
    """Run a batch to ``steps`` through the simulation's run loop, its periodic work attached in this
    order: the thermo row, the C_yy frame, the demixing frame, progress, the checkpoint (``save()``),
    the last three at steps that are multiples of thermo_every as well.  ``should_stop()`` is polled at the start and
    after every event; returns True if it stopped the batch before ``steps``.

    The frames' analysis (C_yy, coherence, demixing accumulations) runs in one worker thread, in the
    order the frames were taken, on host copies of the snapshots, while the run goes on (numpy
    releases the interpreter lock in its array work); it is waited for before each checkpoint and
    before returning, so the accumulators hold every frame whenever anything reads them, the same
    values as frame by frame in the run loop."""
    from concurrent.futures import ThreadPoolExecutor

    from ..triggers import Periodic

    steps, thermo_every, correlation_every = settings.steps, settings.thermo_every, settings.correlation_every
    checkpoint_every = settings.checkpoint_every if settings.checkpoint_dir is not None else 0

    def record(s) -> None:
        rows.append(s.thermo())

    taken: dict = {}

    def snapshots(s) -> list:
        """The batch's snapshots at this step, copied from the device once for the C_yy and the
        demixing frame alike (their steps coincide where demixing_every is a multiple of
        correlation_every)."""
        if taken.get("step") != s.step:
            taken.update(step=s.step, snaps=s.snapshots() if len(batch) > 1 else [s.snapshot()])
        return taken["snaps"]

    pending: list = []   # the frames' analysis submitted to ``pool`` (made below) and not yet waited for

    def drain() -> None:
        """Wait for the frames' analysis submitted so far (its first error is raised here)."""
        while pending:
            pending.pop(0).result()

    def accumulate_frames(snaps) -> None:
        for c, k, snap in zip(corrs, cohs, snaps):
            c.accumulate(snap)
            k.accumulate(snap)

    def accumulate_demixing(snaps) -> None:
        for d, snap in zip(dmxs, snaps):
            d.accumulate(snap)

    def frame(s) -> None:
        if s.time >= settings.average_from - 1e-12:
            pending.append(pool.submit(accumulate_frames, snapshots(s)))

    def demix(s) -> None:
        if s.time >= settings.average_from - 1e-12:
            pending.append(pool.submit(accumulate_demixing, snapshots(s)))

    def advance(s) -> None:
        progress.update(len(batch) * thermo_every)

    def checkpoint(s) -> None:
        if s.step < steps:
            drain()
            save()

    ops = [(record, thermo_every)]
    if correlation_every:
        ops.append((frame, math.lcm(thermo_every, correlation_every)))
    if settings.demixing_every:
        ops.append((demix, math.lcm(thermo_every, settings.demixing_every)))
    if progress is not None:
        ops.append((advance, thermo_every))
    if checkpoint_every:
        ops.append((checkpoint, math.lcm(thermo_every, checkpoint_every)))
    if should_stop is not None and should_stop():
        return True
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="warplane-frames")
    for op, k in ops:
        sim.attach(op, Periodic(k))
    try:
        sim.run(steps - sim.step, until=should_stop)
        drain()
    finally:
        for op, _ in ops:
            sim.detach(op)
        pool.shutdown()   # waits for what is still running (after an error in the run)
    return sim.step < steps


def _legacy_settings(device, steps, thermo_every, average_from, precision=None, skin=0.4, replicas_per_batch=1,
                     on_done=None, should_stop=None, progress=None, correlation_every=0, checkpoint_dir=None,
                     checkpoint_every=0):
    """The earlier call ``run_points(points, device, steps, thermo_every, average_from, ...)``, read
    as (BatchSettings, on_done, should_stop, progress)."""
    settings = BatchSettings(device, steps, thermo_every, average_from, precision=precision, skin=skin,
                             replicas_per_batch=replicas_per_batch, correlation_every=correlation_every,
                             checkpoint_dir=checkpoint_dir, checkpoint_every=checkpoint_every)
    return settings, on_done, should_stop, progress


def run_points(points: Sequence[StatePoint], settings: BatchSettings, *args,
               on_done: Callable[[dict, dict], None] | None = None, should_stop: Callable[[], bool] | None = None,
               progress=None, **kwargs) -> list[dict]:
    """Run state points and return their results (see :func:`~warplane.sweep.point_result`).

    Points of equal L are run ``settings.replicas_per_batch`` at a time: a batch of one is a
    :class:`~warplane.Simulation`, a larger one an :class:`~warplane.Ensemble` (a replica follows the
    trajectory of its system run alone); each point starts from its :attr:`StatePoint.run_seed`.
    ``settings.correlation_every`` > 0: every that many steps at t >= average_from, each point's
    snapshot is added to its C_yy (2 sigma cells; one host copy of the batch's state per frame).
    ``settings.checkpoint_dir``: the batch in flight is checkpointed there (exact state, series, C_yy
    sums) when ``should_stop()`` turns true and, with ``checkpoint_every`` > 0, every that many steps;
    a later call continues it from there bit for bit.  Without it an unfinished batch is dropped.

    The earlier form ``run_points(points, device, steps, thermo_every, average_from, precision=None,
    skin=0.4, replicas_per_batch=1, on_done=None, should_stop=None, progress=None,
    correlation_every=0, checkpoint_dir=None, checkpoint_every=0)`` still works (the same arguments,
    positional or by name, make the BatchSettings).

    Parameters
    ----------
    points : sequence of StatePoint
        The points, batched in this order by L.
    settings : BatchSettings
        How they are computed.
    *args, **kwargs
        Only in the earlier form: its arguments after ``device`` (given as ``settings``).
    on_done : callable or None, default None
        ``on_done(result, series)`` for each point of a batch when the batch ends.
    should_stop : callable or None, default None
        Polled every ``thermo_every`` steps; True: return the results so far.
    progress : object or None, default None
        Gets ``update(point_steps)`` (e.g. a tqdm bar).
    """
    if not isinstance(settings, BatchSettings):
        given = {k: v for k, v in (("on_done", on_done), ("should_stop", should_stop), ("progress", progress))
                 if v is not None}
        settings, on_done, should_stop, progress = _legacy_settings(settings, *args, **given, **kwargs)
    elif args or kwargs:
        raise TypeError(f"run_points(points, settings: BatchSettings, on_done=, should_stop=, progress=) takes no "
                        f"other arguments; got {len(args)} more positional and {sorted(kwargs)}")
    from ..simulation import SimulationError

    results = []
    for batch in _batches(points, settings.replicas_per_batch):
        try:
            done = _run_one_batch(batch, settings, should_stop, progress)
        except SimulationError as err:
            names = ", ".join(pt.key for pt in batch)
            raise SimulationError(f"state point(s) {names}: {err}", err.step) from None
        if done is None:
            return results
        for res, series in done:
            results.append(res)
            if on_done is not None:
                on_done(res, series)
        if settings.checkpoint_dir is not None:     # the batch is done: its checkpoint is of no use
            _checkpoint_path(Path(settings.checkpoint_dir), batch).unlink(missing_ok=True)
    return results


def _start_batch(batch: Sequence[StatePoint], settings: BatchSettings, ck: Path | None, ck_settings: dict,
                 should_stop, progress):
    """(sim, rows, corrs, cohs, dmxs): a batch continued from its checkpoint, or started with the
    initial protocol."""
    from ..analysis import SpeciesDemixing, TransverseCoherence, VelocityCorrelation
    from ..ensemble import Ensemble
    from ..simulation import Simulation

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"dt = .* is large", category=RuntimeWarning)
        resumed = None if ck is None else _resume_batch(ck, settings.device, ck_settings)
        if resumed is not None:
            if progress is not None:
                progress.update(len(batch) * resumed[0].step)
            return resumed
        common = dict(device=settings.device, precision=settings.precision, skin=settings.skin,
                      sort_every=settings.sort_every, should_stop=should_stop)
        if len(batch) == 1:
            sim = Simulation(batch[0].params, seed=batch[0].run_seed, **common)
        else:
            sim = Ensemble([pt.params for pt in batch], seeds=[pt.run_seed for pt in batch], **common)
    return (sim, [sim.thermo()], [VelocityCorrelation(cell_size=2.0) for _ in batch],
            [TransverseCoherence(cell_size=2.0) for _ in batch], [SpeciesDemixing() for _ in batch])


def _run_one_batch(batch: Sequence[StatePoint], settings: BatchSettings, should_stop, progress):
    """[(result, series)] of a batch run to the end, or None when it was stopped (then checkpointed
    where ``settings.checkpoint_dir`` says)."""
    from .._warp import device_name
    from ..simulation import ProtocolInterrupted

    t0 = time.perf_counter()
    ck = None if settings.checkpoint_dir is None else _checkpoint_path(Path(settings.checkpoint_dir), batch)
    ck_settings = _batch_settings(batch, settings)
    try:
        sim, rows, corrs, cohs, dmxs = _start_batch(batch, settings, ck, ck_settings, should_stop, progress)
    except ProtocolInterrupted:     # stopped in the initial protocol: nothing to checkpoint yet
        return None
    if sim.step < settings.steps and _run_batch(sim, batch, settings, rows, corrs, cohs, dmxs, should_stop,
                                                progress,
                                                lambda: _save_batch(ck, sim, ck_settings, rows, corrs, cohs, dmxs)):
        if ck is not None:
            _save_batch(ck, sim, ck_settings, rows, corrs, cohs, dmxs)
        return None
    wall = time.perf_counter() - t0
    card = device_name(sim.device)     # which card: point files of several machines can be told apart
    cols = {k: np.array([np.atleast_1d(r[k]) for r in rows]) for k in rows[0]}   # (samples, R)
    done = []
    for i, pt in enumerate(batch):
        series = {k: v[:, i if v.shape[1] > 1 else 0] for k, v in cols.items()}  # time, step: shared
        series["step"] = series["step"].astype(np.int64)
        res = point_result(pt, series, settings.average_from, corrs[i] if settings.correlation_every else None,
                           cohs[i] if settings.correlation_every else None,
                           dmxs[i] if settings.demixing_every else None)
        res.update(device=sim.device, device_name=card, precision=sim.precision,
                   replicas_in_batch=len(batch), batch_wall_seconds=wall,
                   step_path=sim.engine.plan.path,  # how it was stepped (same trajectory either way)
                   unsafe_blocks=sim.unsafe_blocks)   # CUDA graph blocks redone (since a resume)
        if sim.sort_every:          # as the simulation ran it
            res["sort_every"] = sim.sort_every
        done.append((res, series))
    return done


def _ignore_sigint() -> None:
    """Ctrl-C reaches the whole process group; only the parent handles it."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


#: Seconds between a worker process's checks that the sweep's process is still there.
PARENT_POLL_SECONDS = 0.5


def _exit_with_parent(parent: int) -> None:
    """Leave this worker process at once, silently, when the process that started it is gone
    (killed with SIGKILL: it can take no result any more, and the point it had is computed again
    by the next run, from its checkpoint where there is one)."""
    import os

    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(0)


def _start_worker(parent: int) -> None:
    """Worker initialiser: Ctrl-C ignored (:func:`_ignore_sigint`), and a daemon thread that ends the
    worker when the sweep's process ``parent`` is gone (:func:`_exit_with_parent`) -- orphaned
    workers printed BrokenPipeError tracebacks when their point was done."""
    import threading

    _ignore_sigint()
    threading.Thread(target=_exit_with_parent, args=(parent,), name="warplane-parent-watch", daemon=True).start()


def _start_resource_tracker_quietly() -> None:
    """Start multiprocessing's resource tracker (if it is not running yet) with its leaked-semaphore
    warning off: after a SIGKILL of the sweep the tracker removes the pool's semaphores, as it should,
    and would say so in a UserWarning that is of no use to the user."""
    import os
    from multiprocessing import resource_tracker

    old = os.environ.get("PYTHONWARNINGS")
    quiet = "ignore:resource_tracker:UserWarning"
    os.environ["PYTHONWARNINGS"] = quiet if not old else f"{old},{quiet}"
    try:
        resource_tracker.ensure_running()
    finally:
        if old is None:
            del os.environ["PYTHONWARNINGS"]
        else:
            os.environ["PYTHONWARNINGS"] = old


def _precompile(precision) -> None:
    """Compile the CPU kernels here, so that worker processes load them from Warp's kernel cache."""
    from ..params import Params
    from ..simulation import Simulation

    Simulation(Params(L=10.0, init_steps=0), precision=precision).run(1)


def _run_one_point(args):
    point, settings = args
    out = []
    run_points([point], settings, on_done=lambda res, ser: out.append((res, ser)))
    return out[0]


def _run_points_in_processes(todo, settings: BatchSettings, workers: int, on_done, should_stop, bar) -> None:
    """CPU points in ``workers`` processes (Warp's CPU backend runs a kernel on one core); each point
    runs exactly as in :func:`run_points`, so its result is the same bit for bit.  Results are
    written by this process as they arrive; when ``should_stop()`` turns true the workers are
    terminated and their unfinished points dropped (a restart computes them)."""
    import multiprocessing as mp

    _precompile(settings.precision)
    settings = dataclasses.replace(settings, device="cpu", replicas_per_batch=1)
    ctx = mp.get_context("spawn")
    # The workers need only warplane: keep them from re-running the caller's main script (a script
    # without an `if __name__ == "__main__":` guard would otherwise start the sweep again in each).
    main = sys.modules["__main__"]
    hidden = {k: main.__dict__.pop(k) for k in ("__file__",) if k in main.__dict__}
    spec, main.__spec__ = getattr(main, "__spec__", None), None
    import os

    _start_resource_tracker_quietly()
    try:
        pool = ctx.Pool(min(workers, len(todo)), initializer=_start_worker, initargs=(os.getpid(),))
    finally:
        main.__dict__.update(hidden)
        main.__spec__ = spec
    try:
        pending = pool.imap_unordered(_run_one_point, [(pt, settings) for pt in todo])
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
            bar.update(settings.steps)
    finally:
        pool.terminate()
        pool.join()
