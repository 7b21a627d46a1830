"""State points of a sweep on a Dask cluster (``dask.distributed``).

``warplane sweep SWEEP.toml --scheduler ...`` (or ``run_sweep(..., client=...)``, or ``[run] scheduler``)
sends the points of a sweep to Dask workers instead of computing them in this process:

* ``tcp://HOST:PORT`` (any Dask address: ``tls://``, ``ucx://``, ``ws://`` ...): a running scheduler,
  e.g. one of dask-jobqueue's ``SLURMCluster`` or one started by ``dask scheduler``;
* ``local:N``: a :class:`distributed.LocalCluster` of N single-threaded worker processes on this machine;
* ``local-cuda``: dask-cuda's ``LocalCUDACluster``, one worker per GPU of this machine.

A task is one batch of :func:`warplane.sweep.run_points` -- a point on the CPU, an Ensemble batch of
up to ``replicas_per_batch`` points of equal L on CUDA -- a plain function of picklable arguments
(:func:`run_batch`).  The worker returns the results and series; this process writes the point files
(the same files as an in-process sweep, bit for bit on the CPU) as each task finishes.  Where the
worker sees the sweep directory (a shared file system, or a local cluster) it checkpoints the batch
there (``checkpoint_every``), so that a task re-run after its worker died continues where it stopped.
A :class:`~warplane.SimulationError` is caught in the task and returned as the point's failure record
(``phase = "failed"``), so that Dask does not run it again; a batch of several replicas that fails
is re-run point by point on the same worker, so that only the point that blew up is recorded as
failed (a replica follows the trajectory of its system run alone).  Nothing here is imported by
warplane unless a scheduler is asked for: dask and distributed come with ``pip install -e ".[dask]"``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Sequence

from .config import CONFIG_FILE
from .results import failure_result
from .runner import BatchSettings, _batches, _checkpoint_path, _is_cpu, _precompile, run_points
from .scheduler import SCHEDULER_FORMS, SchedulerSpec, parse_scheduler, scheduler_summary  # noqa: F401 (re-exported)

__all__ = ["SchedulerSpec", "parse_scheduler", "connect", "run_batch", "run_on_dask", "SCHEDULER_FORMS"]

_INSTALL = 'pip install -e ".[dask]"  (or: pip install "dask[distributed]")'


def _import_distributed(what: str):
    try:
        import distributed
    except ImportError as err:
        raise ValueError(f"{what} needs dask and distributed, which are not installed ({err}); install them "
                         f"with {_INSTALL}") from None
    return distributed


def dashboard_link(client) -> str | None:
    """The client's dashboard address, or None when the scheduler has none (e.g. bokeh not installed)."""
    try:
        link = client.dashboard_link
    except Exception:       # no dashboard service: KeyError from the scheduler info
        return None
    return link or None


def _check_local_cuda(device: str, what: str) -> None:
    try:
        import dask_cuda  # noqa: F401
    except ImportError as err:
        raise ValueError(f"{what} local-cuda needs dask-cuda, which is not installed ({err}): pip install "
                         f"dask-cuda (NVIDIA GPUs only); or use local:N, or a running scheduler") from None
    from .. import _warp

    try:
        _warp.init()
        n_gpus = _warp.wp.get_cuda_device_count()
    except Exception:
        n_gpus = 0
    if n_gpus < 1:
        raise ValueError(f"{what} local-cuda runs one worker per GPU, but this machine has no CUDA device; "
                         f"use local:N for CPU workers")
    if str(device).split(":")[0] != "cuda":
        raise ValueError(f"{what} local-cuda runs one worker per GPU, but the sweep's device is {device!r}: "
                         f"set [run] device = \"cuda\" or --device cuda")
    if str(device) not in ("cuda", "cuda:0"):
        raise ValueError(f"{what} local-cuda: each dask-cuda worker sees its own GPU as cuda:0; set the "
                         f"sweep's device to \"cuda\" or \"cuda:0\", got {device!r}")


#: Where warplane's local clusters listen: the loopback interface only (scheduler, workers, nannies,
#: dashboard; free ports).  A Dask scheduler runs whatever code its clients send it.
_LOOPBACK = {"host": "127.0.0.1", "scheduler_port": 0, "dashboard_address": "127.0.0.1:0"}


@contextmanager
def connect(scheduler: str | SchedulerSpec, device: str = "cpu", what: str = "--scheduler", timeout: float = 60.0,
            quiet: bool = False):
    """A :class:`distributed.Client` of ``scheduler`` (a string as :func:`parse_scheduler` reads, or a
    SchedulerSpec); a local cluster is started here and shut down on leaving.  ``quiet``: Dask's
    warnings (a nanny's "Restarting worker" ...) are not shown, in this process nor in the workers
    of a local cluster; its errors still are."""
    import logging

    spec = parse_scheduler(scheduler, what) if not isinstance(scheduler, SchedulerSpec) else scheduler
    if spec is None:
        raise ValueError(f"{what}: no scheduler given")
    distributed = _import_distributed(what)
    # Dask's loggers: "distributed" and those of its own level (distributed.client ... do not propagate)
    logs = [logging.getLogger("distributed")] + [
        log for name, log in logging.root.manager.loggerDict.items()
        if name.startswith("distributed.") and isinstance(log, logging.Logger) and log.level != logging.NOTSET]
    shown = [log.level for log in logs]
    if quiet:
        for log in logs:
            log.setLevel(max(log.level, logging.ERROR))
    try:
        with _connected(distributed, spec, device, what, timeout, quiet) as client:
            yield client
    finally:
        for log, level in zip(logs, shown):
            log.setLevel(level)


@contextmanager
def _connected(distributed, spec: SchedulerSpec, device: str, what: str, timeout: float, quiet: bool):
    """The client of :func:`connect` (its local cluster started here, both closed on leaving)."""
    import logging

    cluster = None
    silence = {"silence_logs": logging.ERROR} if quiet else {}
    if spec.kind == "address":
        try:
            client = distributed.Client(spec.address, timeout=timeout)
        except (OSError, TimeoutError) as err:
            raise ValueError(f"{what}: cannot connect to the Dask scheduler at {spec.address} within "
                             f"{timeout:g} s ({err}); is it running?") from None
        except TypeError as err:    # tls:// without certificates: "TLS expects a `ssl_context` argument ..."
            if "ssl" not in str(err).lower():
                raise
            raise ValueError(f"{what}: {spec.address} is a TLS address, but no TLS certificates are configured; "
                             f"give them in Dask's configuration, e.g. the environment variables "
                             f"DASK_DISTRIBUTED__COMM__TLS__CA_FILE, DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT and "
                             f"DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY (README: Security)") from None
    else:
        if spec.kind == "local-cuda":
            _check_local_cuda(device, what)
        try:
            if spec.kind == "local-cuda":
                from dask_cuda import LocalCUDACluster

                cluster = LocalCUDACluster(threads_per_worker=1, preload=[__name__], **_LOOPBACK, **silence)
            else:
                cluster = distributed.LocalCluster(n_workers=spec.n_workers, threads_per_worker=1, processes=True,
                                                   preload=[__name__], **_LOOPBACK, **silence)
        except Exception as err:
            raise ValueError(f"{what} {'local-cuda' if spec.kind == 'local-cuda' else f'local:{spec.n_workers}'}: "
                             f"the local Dask cluster did not start ({type(err).__name__}: {err})") from None
        client = distributed.Client(cluster, timeout=timeout)
    try:
        yield client
    finally:
        log = logging.getLogger("distributed")
        level = log.level
        log.setLevel(logging.ERROR)     # a stopped sweep: "worker still alive after 4 s, killing" ...
        try:
            client.close()
            if cluster is not None:
                cluster.close()
        finally:
            log.setLevel(level)


def dask_setup(worker) -> None:
    """Preload of the workers of warplane's local clusters: Ctrl-C in the terminal reaches the whole
    process group; only the client handles it (it tells the tasks to checkpoint and stop)."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


# ------------------------------------------------------------------------------------ the task
class _StopPoller:
    """``should_stop`` of a task: is the sweep's Dask Event ``name`` set?  Asked at most every
    ``every`` seconds (a round trip to the scheduler); an unreachable scheduler counts as 'no'."""

    def __init__(self, name: str | None, every: float = 1.0):
        self.name, self.every, self.fired, self._next = name, every, False, 0.0

    def __call__(self) -> bool:
        if self.fired or self.name is None:
            return self.fired
        now = time.monotonic()
        if now >= self._next:
            self._next = now + self.every
            try:
                from distributed import Event

                self.fired = bool(Event(self.name).is_set())
            except Exception:
                return False
        return self.fired


def run_batch(points: Sequence, settings: dict) -> dict:
    """Run one batch of state points on this worker (the task of a Dask sweep).

    ``settings``: the fields of :class:`~warplane.sweep.runner.BatchSettings` (``replicas_per_batch`` is
    the batch's own size here) and sweep_file (the checkpoint directory is used only when this
    worker sees ``sweep_file``: the sweep directory is shared) and stop_event (the name of the Dask
    Event the client sets to stop the sweep: the batch is then checkpointed, where the directory is
    shared, and the task returns).  Returns {"done": [(result, series)], "failed": [failure record],
    "stopped": bool}: a point whose simulation fails is a failure record, never an exception."""
    from ..simulation import SimulationError

    ck = settings.get("checkpoint_dir")
    if ck is not None and not Path(settings["sweep_file"]).is_file():
        ck = None               # the sweep directory is not shared with this worker
    names = {f.name for f in dataclasses.fields(BatchSettings)}
    base = BatchSettings(**{k: v for k, v in settings.items() if k in names})
    base = dataclasses.replace(base, checkpoint_dir=ck, checkpoint_every=base.checkpoint_every if ck is not None else 0)

    stop = _StopPoller(settings.get("stop_event"), settings.get("stop_poll_seconds", 1.0))
    if stop():                  # stopped while this task waited on its worker: nothing to do
        return {"done": [], "failed": [], "stopped": True}

    def run(batch):
        done = []
        run_points(batch, dataclasses.replace(base, replicas_per_batch=len(batch)),
                   on_done=lambda res, ser: done.append((res, ser)), should_stop=stop)
        return done

    try:
        return {"done": run(list(points)), "failed": [], "stopped": stop.fired}
    except SimulationError as err:
        if len(points) == 1:
            return {"done": [], "failed": [failure_result(points[0], err, settings)], "stopped": False}
    if ck is not None:          # the batch's checkpoint is of a run that blew up
        _checkpoint_path(Path(ck), list(points)).unlink(missing_ok=True)
    out: dict = {"done": [], "failed": [], "stopped": False}
    for pt in points:           # find the point(s) that failed: each replica runs as its system alone
        if stop():
            out["stopped"] = True
            break
        try:
            out["done"] += run([pt])
        except SimulationError as err:
            out["failed"].append(failure_result(pt, err, settings))
    out["stopped"] = out["stopped"] or stop.fired
    return out


#: How often a running task asks whether the sweep was stopped (a round trip to the scheduler).
STOP_POLL_SECONDS = 1.0
#: How often the client checks for finished tasks and asks ``should_stop`` while none has finished.
WAIT_POLL_SECONDS = 0.2
#: The function each task runs (tests wrap it to count attempts or to kill a worker).
_task = run_batch
#: Times a task's result may be lost with its worker (and computed again by the scheduler) before its
#: points are given up as lost.
MAX_RESULT_LOSSES = 3


def _describe_error(exc: BaseException) -> str:
    name = type(exc).__name__
    if name == "KilledWorker":
        return (f"every worker that ran its task died (KilledWorker: the scheduler gave up after "
                f"distributed.scheduler.allowed-failures retries): {exc}")
    return f"its task raised {name}: {exc}"


def run_on_dask(client, todo: Sequence, rc, out: Path, on_done: Callable[[dict, dict], None],
                on_failed: Callable[[dict], None], should_stop: Callable[[], bool] | None = None,
                progress: bool = True, checkpoint_dir: Path | None = None, label: str = "",
                grace: float = 30.0) -> dict:
    """Run the points ``todo`` of a sweep (run settings ``rc``, a SweepRun) as tasks on ``client``:
    a point a task on the CPU, Ensemble batches of ``rc.replicas_per_batch`` points of equal L on
    CUDA.  ``on_done(result, series)`` and ``on_failed(record)`` are called here as each task ends;
    ``should_stop()`` (polled every ``WAIT_POLL_SECONDS``, 0.2 s) stops the sweep: the tasks not started
    are cancelled, the running ones are told (a Dask Event) to checkpoint their batch and return, and are waited for up to
    ``grace`` seconds.  Returns {"lost": {key: why} (tasks that raised, e.g. KilledWorker), "stopped": bool}."""
    from distributed import Event, as_completed
    from ..progress import progress_bar

    cpu = _is_cpu(rc.device)
    batches = [[pt] for pt in todo] if cpu else _batches(todo, rc.replicas_per_batch)
    # the task's settings: BatchSettings' fields (one definition of what a batch needs) + the sweep file
    settings = {**dataclasses.asdict(BatchSettings.from_run(rc)),
                "checkpoint_dir": None if checkpoint_dir is None else str(Path(checkpoint_dir).resolve()),
                "sweep_file": str((Path(out) / CONFIG_FILE).resolve())}
    link = dashboard_link(client)
    if progress:
        n_workers = len(client.scheduler_info(n_workers=-1).get("workers", {}))
        print(f"warplane: Dask scheduler {client.scheduler.address}, {n_workers} worker(s) now"
              + (f"; dashboard {link}" if link else "; no dashboard"), file=sys.stderr, flush=True)
    if cpu and getattr(client, "cluster", None) is not None and type(client.cluster).__name__ == "LocalCluster":
        _precompile(rc.sim_precision)
    token = uuid.uuid4().hex[:8]
    settings["stop_event"] = f"warplane-stop-{token}"
    settings["stop_poll_seconds"] = STOP_POLL_SECONDS
    futures = {}
    for batch in batches:
        f = client.submit(_task, batch, settings, key=f"warplane-{token}-{batch[0].key}+{len(batch)}", pure=False)
        futures[f] = batch
    lost: dict[str, str] = {}
    losses: dict[str, int] = {}
    stopped = False
    bar = progress_bar(total=len(todo), unit="point", disable=not progress or not todo, dynamic_ncols=True,
                       desc=label or f"{rc.name} ({len(todo)} points on Dask)", mininterval=0.5, smoothing=0.1)
    ac = as_completed(list(futures))
    deadline = math.inf
    try:
        while not ac.is_empty() and time.monotonic() < deadline:
            if not stopped and should_stop is not None and should_stop():
                stopped = True
                deadline = time.monotonic() + grace
                running = {k for keys in client.processing().values() for k in keys}
                client.cancel([f for f in futures if not f.done() and f.key not in running])
                Event(settings["stop_event"], client=client).set()
            got = ac.next_batch(block=False)
            if not got:
                time.sleep(WAIT_POLL_SECONDS)
                continue
            for f in got:
                batch = futures[f]
                if f.status == "lost" and not stopped:
                    # the task ended, but its result was in the memory of a worker that died before it
                    # reached here: the scheduler computes it again (this client still holds it)
                    losses[f.key] = losses.get(f.key, 0) + 1
                    if losses[f.key] <= MAX_RESULT_LOSSES:
                        ac.add(f)
                        continue
                    for pt in batch:
                        lost[pt.key] = (f"its result was lost with its worker {losses[f.key]} times "
                                        "(computed again by the scheduler each time)")
                    bar.update(len(batch))
                elif f.status == "finished":
                    res = f.result()
                    for result, series in res["done"]:
                        on_done(result, series)
                    for record in res["failed"]:
                        on_failed(record)
                    if not res.get("stopped"):
                        bar.update(len(batch))
                elif f.status != "cancelled" and not stopped:
                    why = _describe_error(f.exception())
                    for pt in batch:
                        lost[pt.key] = why
                    bar.update(len(batch))
                f.release()
    finally:
        bar.close()
        rest = [f for f in futures if not f.done()]
        if rest:
            client.cancel(rest)
    return {"lost": lost, "stopped": stopped}
