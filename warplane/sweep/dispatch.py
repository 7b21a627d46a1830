"""A sweep as a whole: :func:`run_sweep` prepares its directory, skips the points already stored and
runs the rest in this process (:func:`warplane.sweep.runner.run_points`), in worker processes (the
CPU's ``workers``) or on a Dask cluster (:mod:`warplane.sweep.dask_runner`), writing each point's file
as it comes back."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from .config import CHECKPOINT_DIR, POINTS_DIR, SweepConfig
from .runner import BatchSettings, _is_cpu, _run_points_in_processes, run_points
from .scheduler import parse_scheduler
from .store import _write_point, _write_point_scalars, finished_keys, prepare_directory

__all__ = ["run_sweep"]


def run_sweep(config: SweepConfig, out_dir: str | Path, device: str | None = None, progress: bool = True,
              overwrite: bool = False, resume: bool = False, on_point: Callable[[dict], None] | None = None,
              should_stop: Callable[[], bool] | None = None, client=None) -> dict:
    """Run every state point of ``config`` not yet stored in ``out_dir``; each result is written as
    soon as it is done.  ``device`` overrides ``[run] device``.  On CPU the points run one by one
    (one Simulation each); on CUDA points of equal L run in Ensemble batches of
    ``replicas_per_batch``.  ``on_point(result)`` is called after each point is written.

    ``client`` (a :class:`distributed.Client`), or ``[run] scheduler``, sends the points to a Dask
    cluster as tasks (:mod:`warplane.sweep.dask_runner`; a point a task on the CPU, a batch a task on CUDA);
    this process writes the same point files as they come back.  There a point whose simulation fails
    is recorded as failed (:func:`failure_result`) and the sweep goes on; a task lost otherwise (its
    workers died: KilledWorker) leaves its points undone, listed in ``"lost"``.  Without a scheduler a
    :class:`~warplane.SimulationError` stops the sweep (it is raised).
    Returns {"computed": [keys], "skipped": [keys], "failed": [keys], "lost": {key: why},
    "interrupted": bool, "out": Path, "total", "wall_seconds"}.
    """
    from ..progress import progress_bar

    if not isinstance(config, SweepConfig):
        raise ValueError(f"config must be a SweepConfig, got {type(config).__name__}")
    if device is not None:
        config = config.replace_run(device=device)
    rc = config.run
    spec = parse_scheduler(rc.scheduler, "run key 'scheduler'")
    out = prepare_directory(config, out_dir, overwrite=overwrite, resume=resume)
    done = finished_keys(out, config)
    points = config.points()
    todo = [pt for pt in points if pt.key not in done]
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
    bar = progress_bar(total=len(todo) * rc.steps, unit="step", disable=not progress or not todo or on_dask,
                       dynamic_ncols=True,
                       desc=f"{rc.name} ({len(todo)} of {len(points)} points)", mininterval=0.5, smoothing=0.1)
    settings = BatchSettings.from_run(rc, checkpoint_dir=out / CHECKPOINT_DIR)
    try:
        if on_dask:
            from contextlib import nullcontext

            from .dask_runner import connect, run_on_dask

            with nullcontext(client) if client is not None else connect(spec, rc.device, "run key 'scheduler'",
                                                                                     quiet=not progress) as c:
                lost = run_on_dask(c, todo, rc, out, on_done, on_failed, should_stop=should_stop, progress=progress,
                                   checkpoint_dir=out / CHECKPOINT_DIR,
                                   label=f"{rc.name} ({len(todo)} of {len(points)} points)")["lost"]
        elif _is_cpu(rc.device) and rc.workers > 1 and len(todo) > 1:
            _run_points_in_processes(todo, settings, rc.workers, on_done, should_stop, bar)
        else:
            run_points(todo, settings, on_done=on_done, should_stop=should_stop, progress=bar)
    finally:
        bar.close()
    if len(computed) + len(failed) == len(todo):   # all done: checkpoints of batches cut differently are stale
        for f in (out / CHECKPOINT_DIR).glob("*.npz"):
            f.unlink()
    return {"computed": computed, "skipped": [pt.key for pt in points if pt.key in done], "failed": failed,
            "lost": lost, "interrupted": len(computed) + len(failed) + len(lost) < len(todo), "out": out,
            "total": len(points),
            "wall_seconds": time.perf_counter() - t0}

