"""The ``warplane`` command line: run, resume, movie, analyze, bench, sweep, phase-diagram.

Exit codes: 0 success; 1 file-system error (disk full, permission ..., also a movie or plot that
could not be written); 2 usage or configuration error; 3 the simulation went bad
(:class:`warplane.SimulationError`); 130 interrupted (SIGINT / SIGTERM; a checkpoint was written,
or nothing when stopped in the initial protocol).  User errors print ``warplane: error: ...``, no traceback.
Every configuration key and command is documented in docs/cli.md.  No physics here.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import os
import signal
import sys
import time
import warnings
from pathlib import Path
from typing import Sequence

EXIT_OK = 0
EXIT_IO = 1
EXIT_USAGE = 2
EXIT_RUN = 3
EXIT_INTERRUPTED = 130

#: Files a run directory holds (``--overwrite`` removes exactly these, nothing else).
CONFIG_FILE = "config.toml"
TRAJECTORY_FILE = "trajectory.gsd"
THERMO_FILE = "thermo.csv"
CHECKPOINT_FILE = "checkpoint.npz"
MOVIE_FILE = "movie.mp4"
PHI_PLOT_FILE = "order_parameter.png"
ANALYSIS_DIR = "analysis"
ANALYSIS_FILES = ("order_parameter.csv", "order_parameter.png", "profiles.csv", "profiles.png",
                  "velocity_correlation.csv", "velocity_correlation.npz", "velocity_correlation.png", "summary.json")
RUN_FILES = (CONFIG_FILE, TRAJECTORY_FILE, THERMO_FILE, CHECKPOINT_FILE, MOVIE_FILE, PHI_PLOT_FILE)


class UsageError(ValueError):
    """A command-line or configuration error (exit code 2)."""


class NotAvailableError(RuntimeError):
    """A command whose implementation is not in this installation (exit code 2)."""


def _say(quiet: bool, *msg) -> None:
    if not quiet:
        print(*msg, file=sys.stderr, flush=True)


def _warn(message: str) -> None:
    print(f"warplane: warning: {message}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------ signals
class _Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM outside the run loop (loading, the end-of-run movie, `warplane movie` ...):
    raised at once, so that writers in progress remove their temporary files on the way out."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_interrupted(signum, frame):
    raise _Interrupted(signum)


def _signal_name(exc: BaseException) -> str:
    signum = getattr(exc, "signum", signal.SIGINT)
    return signal.Signals(signum).name


class _StopFlag:
    """SIGINT/SIGTERM set a flag checked between chunks of steps (a second SIGINT aborts at once)."""

    #: The flags entered and not yet left, innermost last (the initial protocol polls the innermost).
    active: list = []

    def __init__(self):
        self.signum: int | None = None
        self._old: dict = {}

    def stopped(self) -> bool:
        return self.signum is not None

    def _handler(self, signum, frame):
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handler)
            except ValueError:  # not the main thread: no handlers
                pass
        _StopFlag.active.append(self)
        return self

    def release(self) -> None:
        """Give the signals back their previous handlers (idempotent)."""
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}

    def __exit__(self, *exc):
        self.release()
        if self in _StopFlag.active:
            _StopFlag.active.remove(self)
        return False


# ------------------------------------------------------------------------------------ thermo CSV
class _ThermoCSV:
    """thermo.csv: one row per ``thermo_every`` steps, floats written with full precision (repr)."""

    def __init__(self, path: Path, mode: str):
        self.path = path
        self._fh = path.open(mode, newline="", encoding="utf-8")
        self._writer = csv.writer(self._fh)
        self._header: list[str] | None = None
        if mode == "a":
            with path.open(newline="", encoding="utf-8") as fh:
                first = next(csv.reader(fh), None)
            self._header = first

    def write(self, row: dict) -> None:
        if self._header is None:
            self._header = list(row)
            self._writer.writerow(self._header)
        self._writer.writerow([_fmt(row[k]) for k in self._header])

    def sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            self._fh.close()


def _fmt(value) -> str:
    import numpy as np

    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return repr(float(value))


def read_thermo(path: str | os.PathLike) -> dict:
    """thermo.csv as {column: numpy array} (``step`` as int64)."""
    import numpy as np

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    cols = list(zip(*body)) if body else [() for _ in header]
    return {h: np.array(c, dtype=np.int64 if h == "step" else np.float64) for h, c in zip(header, cols)}


def _thermo_rows(path: Path, last_step: int) -> tuple[list, list, int]:
    """(header, rows up to last_step, rows in the file), reading only."""
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a warplane thermo file (not UTF-8 text)") from None
    if not rows:
        return [], [], 0
    header, body = rows[0], [r for r in rows[1:] if r]
    if "step" not in header:
        raise UsageError(f"{path}: not a warplane thermo file (no 'step' column)")
    i = header.index("step")
    keep, previous = [], -1
    for r in body:  # rows up to the checkpoint are complete (fsynced before it); stop at the first odd one
        try:
            step = int(r[i])
        except (ValueError, IndexError):
            break
        if len(r) != len(header) or step > last_step or step <= previous:
            break
        keep.append(r)
        previous = step
    return header, keep, len(body)


def _truncate_thermo(path: Path, last_step: int) -> int:
    """Drop rows with step > last_step (written after the checkpoint); returns rows kept."""
    from .io.atomic import atomic_write

    header, keep, n_body = _thermo_rows(path, last_step)
    if not header:
        return 0
    if len(keep) != n_body:
        with atomic_write(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            w.writerows(keep)
    return len(keep)


# ------------------------------------------------------------------------------------ run loop
def _run_directory_check(out: Path, overwrite: bool) -> None:
    """Refuse an output path that is a file, or a non-empty directory without ``--overwrite``
    (nothing is changed here: the old files go only when the new run is ready to start)."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"output path {str(out)!r} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise UsageError(f"output directory {str(out)!r} already exists and is not empty; use --overwrite "
                         f"to replace its warplane files, or 'warplane resume {out}' to continue that run")


def _clear_run_directory(out: Path) -> None:
    """--overwrite: remove the run files of the table in docs/cli.md and warplane's leftovers, nothing else."""
    for name in RUN_FILES + tuple(f"{ANALYSIS_DIR}/{f}" for f in ANALYSIS_FILES):
        p = out / name
        if p.is_file():
            p.unlink()
    _remove_leftovers(out, quiet=True)


def _remove_leftovers(out: Path, quiet: bool) -> list[Path]:
    """Remove the temporary files warplane's own writers leave when killed (kill -9 during a checkpoint,
    a movie ...): ``.<run file>.<random>.tmp``, ``.<name>.mp4.<random>.part.mp4`` and the like."""
    from .io.atomic import leftover_temporaries

    found = leftover_temporaries(out, RUN_FILES, movies=True)
    found += leftover_temporaries(out / ANALYSIS_DIR, ANALYSIS_FILES)
    for p in found:
        p.unlink(missing_ok=True)
    if found:
        _say(quiet, f"warplane: removed {len(found)} temporary file(s) left by an interrupted write: "
                    + ", ".join(p.name for p in found))
    return found


def _simulation_error_message(err, out: Path, checkpoint_step: int | None) -> str:
    hint = (f"the last good checkpoint (step {checkpoint_step}) is kept in {out / CHECKPOINT_FILE}"
            if checkpoint_step is not None else "no checkpoint was written")
    return (f"the simulation failed at step {err.step}: {err}\n"
            f"warplane: {hint} (inspect it with warplane.io.load_checkpoint); fix the configuration "
            f"(e.g. a smaller dt) and start a new run")


def _graph_block() -> int:
    """Steps per captured CUDA graph of a Simulation made with the default arguments."""
    import inspect

    from .simulation import Simulation

    return int(inspect.signature(Simulation.__init__).parameters["graph_block"].default)


class _Run:
    """One run in a directory: the simulation, its writers and its bookkeeping."""

    def __init__(self, out: Path, config, sim, resume: bool, quiet: bool):
        from .io import GSDWriter

        self.out, self.config, self.sim, self.quiet = out, config, sim, quiet
        rc = config.run
        self.every = {"thermo": rc.thermo_every, "trajectory": rc.trajectory_every,
                      "checkpoint": rc.checkpoint_every}
        self.chunk = 200 if sim.device == "cpu" else 1000
        if sim.device != "cpu":
            block = _graph_block()
            odd = [f"{k}_every = {v}" for k, v in self.every.items() if v % block]
            if odd:
                _warn(f"{', '.join(odd)} not a multiple of {block}: steps between those events run outside "
                      "captured CUDA graphs (slower)")
        self.checkpoint_step: int | None = sim.step if resume else None
        mode = "a" if resume else "x"
        self.gsd = GSDWriter(out / TRAJECTORY_FILE, sim, mode=mode)
        self.thermo = _ThermoCSV(out / THERMO_FILE, "a" if resume else "x")
        self._row_cache: tuple = (None, None)
        if not resume:
            self._record(events=("thermo", "trajectory", "checkpoint"))

    def _row(self) -> dict:
        """``sim.thermo()`` at the current step, computed once for the thermo row and the frame's log."""
        if self._row_cache[0] != self.sim.step:
            self._row_cache = (self.sim.step, self.sim.thermo())
        return self._row_cache[1]

    def _write_thermo(self, sim) -> None:
        self.thermo.write(self._row())

    def _write_frame(self, sim) -> None:
        self.gsd.write(sim.snapshot(), log=self._row())

    def _checkpoint(self, sim) -> None:
        self.save_checkpoint()

    def _record(self, events) -> None:
        """The initial record (step 0; a run does not fire at the step it starts from)."""
        ops = {"thermo": self._write_thermo, "trajectory": self._write_frame, "checkpoint": self._checkpoint}
        for name in events:
            ops[name](self.sim)

    def save_checkpoint(self) -> None:
        """Make the trajectory and thermo files durable up to this step, then write the checkpoint."""
        from .io import save_checkpoint
        from .io.atomic import fsync_path

        self.gsd.flush()
        fsync_path(self.gsd.path)
        self.thermo.sync()
        save_checkpoint(self.sim, self.out / CHECKPOINT_FILE,
                        extra={"run_name": self.config.run.name, "steps": self.config.run.steps})
        self.checkpoint_step = self.sim.step

    def loop(self, stop: _StopFlag) -> None:
        """Run to ``steps`` through the simulation's run loop: thermo rows, trajectory frames,
        checkpoints and the progress bar attached on their triggers (in that order at a common
        step); the stop flag is polled after every event."""
        from tqdm import tqdm

        from .triggers import Periodic

        sim = self.sim
        end = self.config.run.steps
        dt = self.config.params.dt
        bar = tqdm(total=end, initial=sim.step, unit="step", disable=self.quiet, dynamic_ncols=True,
                   file=sys.stderr, desc=self.config.run.name, mininterval=0.5, smoothing=0.1)
        shown = [sim.step]

        def progress(s) -> None:
            bar.update(s.step - shown[0])
            shown[0] = s.step
            bar.set_postfix_str(f"t={s.step * dt:.1f}/{end * dt:g}", refresh=False)

        ops = [(self._write_thermo, self.every["thermo"]), (self._write_frame, self.every["trajectory"]),
               (self._checkpoint, self.every["checkpoint"]), (progress, self.chunk)]
        for op, k in ops:
            sim.attach(op, Periodic(k))
        try:
            if sim.step < end and not stop.stopped():
                sim.run(end - sim.step, until=stop.stopped)
        finally:
            for op, _ in ops:
                sim.detach(op)
            progress(sim)
            bar.close()

    def close(self) -> None:
        self.gsd.close()
        self.thermo.close()


def _execute(out: Path, config, sim, resume: bool, quiet: bool, stop: "_StopFlag") -> int:
    """Run to config.run.steps with trajectory, thermo and checkpoints; movie and plot at the end.
    A signal caught by ``stop`` (also one that came before the loop) ends the run with a checkpoint."""
    from .simulation import SimulationError

    run = _Run(out, config, sim, resume, quiet)
    t0, s0 = time.perf_counter(), sim.step
    try:
        try:
            run.loop(stop)
        except SimulationError as err:
            print(f"warplane: error: {_simulation_error_message(err, out, run.checkpoint_step)}",
                  file=sys.stderr, flush=True)
            return EXIT_RUN
        if stop.signum is not None:
            run.save_checkpoint()
            name = signal.Signals(stop.signum).name
            print(f"warplane: interrupted by {name} at step {sim.step} (t = {sim.time:g}); checkpoint "
                  f"written; continue with 'warplane resume {out}'", file=sys.stderr, flush=True)
            return EXIT_INTERRUPTED
        if run.checkpoint_step != sim.step:
            run.save_checkpoint()
    finally:
        run.close()
    wall = time.perf_counter() - t0
    rate = (sim.step - s0) / wall if wall > 0 else float("nan")
    _say(quiet, f"warplane: {config.run.name}: {sim.step - s0} steps in {wall:.1f} s ({rate:.0f} steps/s), "
                f"t = {sim.time:g}; output in {out}")
    stop.release()  # the run is complete and checkpointed: Ctrl-C during the movie stops at once
    return _finish_outputs(out, config, quiet, step=sim.step)


def _finish_outputs(out: Path, config, quiet: bool, step: int | None = None) -> int:
    """The Phi(t) plot and the movie of a finished run.  A file that cannot be written (a full disk,
    ffmpeg failing) is an error naming it (exit 1; the run itself is complete and checkpointed); a
    signal stops at once (exit 130) and leaves no partial file."""
    code = EXIT_OK
    done = (f"the run itself is complete (checkpoint at step {step})" if step is not None
            else "the run itself is complete")
    try:
        if config.run.plot:
            try:
                plot_order_parameter(out / THERMO_FILE, out / PHI_PLOT_FILE, title=config.run.name)
                _say(quiet, f"warplane: wrote {out / PHI_PLOT_FILE}")
            except OSError as err:
                print(f"warplane: error: could not write {out / PHI_PLOT_FILE}: {err}; {done}",
                      file=sys.stderr, flush=True)
                code = EXIT_IO
            except ValueError as err:
                _warn(f"could not write the order-parameter plot: {err}")
        if config.run.movie:
            try:
                path = make_movie(out, config, quiet=quiet)
                _say(quiet, f"warplane: wrote {path}")
            except NotAvailableError as err:
                _warn(f"no movie: {err}")
            except OSError as err:
                print(f"warplane: error: {err}; {done}; make the movie with 'warplane movie {out}'",
                      file=sys.stderr, flush=True)
                code = EXIT_IO
            except (ValueError, RuntimeError) as err:
                _warn(f"could not write the movie: {err}")
    except KeyboardInterrupt as exc:
        print(f"warplane: interrupted by {_signal_name(exc)} while writing the plot and movie; {done}; no "
              f"partial file was left; make them with 'warplane resume {out}' or 'warplane movie {out}'",
              file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    return code


def plot_order_parameter(thermo_path: Path, png_path: Path, title: str = "") -> None:
    """Phi(t) (eq. def-phi, strips parallel to x) from thermo.csv as a PNG, written atomically."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from .io.atomic import atomic_write

    data = read_thermo(thermo_path)
    if "order_parameter" not in data or data["time"].size == 0:
        raise ValueError(f"{thermo_path} has no order_parameter rows")
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    ax.plot(data["time"], data["order_parameter"], lw=1.2, label=r"$\Phi$ (strips $\parallel x$)")
    if "order_parameter_y" in data:
        ax.plot(data["time"], data["order_parameter_y"], lw=0.8, alpha=0.7, label=r"$\Phi_y$ (strips $\parallel y$)")
    ax.set_xlabel(r"$t\ [\sqrt{m\sigma^2/\epsilon}]$")
    ax.set_ylabel(r"$\Phi$")
    ax.set_ylim(0, 1)
    ax.set_title(title)
    ax.legend(loc="upper left", frameon=False)
    fig.tight_layout()
    try:
        with atomic_write(png_path, "wb") as fh:
            fig.savefig(fh, format="png")
    finally:
        plt.close(fig)


# ------------------------------------------------------------------------------------ commands
def _load_run_config(args):
    from .config import default_config, load_config

    if args.config:
        config = load_config(args.config, steps=args.steps)  # --steps may stand in for steps / t_end
    else:
        config = default_config()
    changes = {}
    if args.steps is not None and args.steps != config.run.steps:
        changes["steps"] = args.steps
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.device is not None:
        changes["device"] = args.device
    if args.name is not None:
        changes["name"] = args.name
    if changes:
        config = config.replace_run(**changes)
    return config


def _make_simulation(config, quiet: bool):
    """The run's Simulation (its initial protocol stops early when the active _StopFlag is set)."""
    from .simulation import Simulation

    should_stop = _StopFlag.active[-1].stopped if _StopFlag.active else None
    rc = config.run
    _say(quiet, f"warplane: {rc.name}: N = {config.params.N}, L = {config.params.L:g}, V0 = {config.params.V0:g}, "
                f"a_y/a_x = {config.params.friction_ratio:g}, {rc.steps} steps (t = {rc.steps * config.params.dt:g}) "
                f"on {rc.device}; initial protocol ({config.params.init_steps} steps) ...")
    with _dt_warning_shown():
        return Simulation(config.params, device=rc.device, seed=rc.seed, precision=rc.sim_precision,
                          skin=rc.skin, should_stop=should_stop)


@contextlib.contextmanager
def _dt_warning_shown():
    """The large-dt warning of Params was printed once already (``warplane: warning:``): hide repeats."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"dt = .* is large", category=RuntimeWarning)
        yield


def cmd_run(args) -> int:
    from .io.atomic import atomic_write_text
    from .simulation import ProtocolInterrupted, SimulationError

    config = _load_run_config(args)
    for w in config.warnings:
        _warn(w)
    out = Path(args.out) if args.out else Path("runs") / config.run.name
    _run_directory_check(out, args.overwrite)
    _check_device(config.run.device)
    with _StopFlag() as stop:
        try:
            sim = _make_simulation(config, args.quiet)
        except SimulationError as err:
            print(f"warplane: error: the initial protocol failed at step {err.step}: {err}", file=sys.stderr)
            return EXIT_RUN
        except ProtocolInterrupted as err:
            kept = " (its files are unchanged)" if out.is_dir() else ""
            print(f"warplane: interrupted by {signal.Signals(stop.signum).name} during the initial protocol "
                  f"(step {err.step} of {err.steps}): there is no checkpoint before the protocol ends, so "
                  f"nothing was written to {out}{kept}; start the run again", file=sys.stderr, flush=True)
            return EXIT_INTERRUPTED
        # every check passed and the run can start: only now is the directory changed
        if args.overwrite and out.is_dir():
            _clear_run_directory(out)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / CONFIG_FILE, config.to_toml())
        return _execute(out, config, sim, resume=False, quiet=args.quiet, stop=stop)


def _check_device(device: str) -> None:
    from . import _warp

    try:
        _warp.resolve_device(device)
    except (ValueError, RuntimeError) as err:
        raise UsageError(f"device {device!r} is not available: {err}") from None


def cmd_resume(args) -> int:
    """Continue a run.  Every check (configuration, checkpoint, files, device, the simulation built)
    passes before anything in the run directory is changed: a refused resume leaves it as it was."""
    from .config import load_config
    from .io import read_checkpoint, truncate_trajectory
    from .io.atomic import atomic_write_text
    from .io.trajectory import frame_steps
    from .simulation import Simulation

    out = Path(args.dir)
    if not out.is_dir():
        raise UsageError(f"run directory {str(out)!r} does not exist")
    for name in (CONFIG_FILE, CHECKPOINT_FILE):
        if not (out / name).is_file():
            raise UsageError(f"{str(out)!r} is not a resumable warplane run: {name} is missing")
    config = load_config(out / CONFIG_FILE)
    for w in config.warnings:
        _warn(w)
    state, _ = read_checkpoint(out / CHECKPOINT_FILE)
    saved = state["params"][0]
    if saved != config.params.to_dict():
        raise UsageError(f"{out / CONFIG_FILE}: [params] differ from the checkpoint's parameters {saved}; "
                         "a resumed run must keep its parameters")
    if args.steps is not None:
        config = config.replace_run(steps=args.steps)
    if args.device is not None:
        config = config.replace_run(device=args.device)
    step = int(state["step"])
    rc = config.run
    if step > rc.steps:
        raise UsageError(f"the checkpoint is at step {step}, beyond the requested total of {rc.steps} steps")
    # trajectory and thermo: what is kept up to the checkpoint must be complete (checked, not yet cut)
    for name in (TRAJECTORY_FILE, THERMO_FILE):
        if not (out / name).is_file():
            raise UsageError(f"{str(out)!r}: {name} is missing; cannot continue the run's files")
    steps_on_disk = frame_steps(out / TRAJECTORY_FILE)
    kept = [i for i, s in enumerate(steps_on_disk) if s <= step]
    if kept != list(range(len(kept))):
        raise UsageError(f"{out / TRAJECTORY_FILE}: frame steps are not increasing; the run directory is "
                         "inconsistent")
    frames = len(kept)
    _, kept_rows, _ = _thermo_rows(out / THERMO_FILE, step)
    rows = len(kept_rows)
    want_frames, want_rows = step // rc.trajectory_every + 1, step // rc.thermo_every + 1
    if frames != want_frames or rows != want_rows:
        raise UsageError(f"{str(out)!r}: the trajectory has {frames} frames and thermo.csv {rows} rows up to "
                         f"step {step}; expected {want_frames} and {want_rows} (trajectory_every = "
                         f"{rc.trajectory_every}, thermo_every = {rc.thermo_every}); were they changed?")
    if frames:
        last = steps_on_disk[frames - 1]
        if last != (step // rc.trajectory_every) * rc.trajectory_every:
            raise UsageError(f"{str(out)!r}: the last trajectory frame is at step {last}, not at the "
                             "expected step; the run directory is inconsistent")
    sim = None
    if step < rc.steps or args.device is not None:
        _check_device(rc.device)
    if step < rc.steps:
        with _dt_warning_shown():
            sim = Simulation.from_state_dict(state, device=rc.device)
    # every check passed: now the directory may change
    _remove_leftovers(out, args.quiet)
    truncate_trajectory(out / TRAJECTORY_FILE, step)
    _truncate_thermo(out / THERMO_FILE, step)
    text = config.to_toml()
    if (out / CONFIG_FILE).read_text(encoding="utf-8") != text:
        atomic_write_text(out / CONFIG_FILE, text)
    if sim is None:
        _say(args.quiet, f"warplane: {rc.name} is already complete ({step} steps)")
        missing_outputs = ((rc.plot and not (out / PHI_PLOT_FILE).exists())
                           or (rc.movie and not (out / MOVIE_FILE).exists()))
        return _finish_outputs(out, config, args.quiet, step=step) if missing_outputs else EXIT_OK
    _say(args.quiet, f"warplane: resuming {rc.name} at step {step} (t = {sim.time:g}) of {rc.steps}")
    with _StopFlag() as stop:
        return _execute(out, config, sim, resume=True, quiet=args.quiet, stop=stop)


def make_movie(out: Path, config=None, quiet: bool = True, path: Path | None = None, fps: int | None = None,
               stride: int | None = None) -> Path:
    """Render trajectory.gsd of a run directory into an MP4 (needs :mod:`warplane.render`)."""
    try:
        from .render import render_movie
    except ImportError:
        raise NotAvailableError("movie rendering (warplane.render.render_movie) is not available yet "
                                "in this installation") from None
    from .config import load_config

    config = config or load_config(out / CONFIG_FILE)
    traj = out / TRAJECTORY_FILE
    if not traj.is_file():
        raise UsageError(f"{str(out)!r} has no {TRAJECTORY_FILE}")
    path = path or out / MOVIE_FILE
    render_movie(_Frames(traj, stride or config.run.movie_stride), path, params=config.params,
                 fps=fps or config.run.movie_fps, progress=not quiet)
    return path


class _Frames:
    """Lazy, sized view of every ``stride``-th frame of a trajectory (for progress bars)."""

    def __init__(self, path: Path, stride: int):
        from .io import trajectory_length

        self.path, self.stride = path, max(1, int(stride))
        self._n = len(range(trajectory_length(path))[:: self.stride])

    def __len__(self) -> int:
        return self._n

    def __iter__(self):
        from .io import read_trajectory

        return read_trajectory(self.path, stride=self.stride)


def cmd_movie(args) -> int:
    out = Path(args.dir)
    if not (out / CONFIG_FILE).is_file():
        raise UsageError(f"{str(out)!r} is not a warplane run directory ({CONFIG_FILE} is missing)")
    path = make_movie(out, quiet=args.quiet, path=Path(args.output) if args.output else None, fps=args.fps,
                      stride=args.stride)
    _say(args.quiet, f"warplane: wrote {path}")
    return EXIT_OK


def _save_png(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    from .io.atomic import atomic_write

    try:
        with atomic_write(path, "wb") as fh:
            fig.savefig(fh, format="png", dpi=120)
    finally:
        plt.close(fig)


def _write_csv(path: Path, columns: dict) -> None:
    from .io.atomic import atomic_write

    names = list(columns)
    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names)):
            w.writerow([_fmt(v) for v in row])


def analyze_run(out: Path, t_min: float | None = None, quiet: bool = True) -> dict:
    """Phi(t), strip profiles (rho_A, T_A, <u>; eq. T-def) and C_yy (eq. correlation) of a run
    directory into ``DIR/analysis/`` (CSV, NPZ, PNG, summary.json).  Time averages use the frames
    with t >= t_min (default: the second half of the run).  Returns the summary."""
    import json

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    try:
        from .analysis import Profiles, VelocityCorrelation, time_average
    except ImportError:
        raise NotAvailableError("the analysis package (warplane.analysis: Profiles, VelocityCorrelation) "
                                "is not available yet in this installation") from None
    from .config import load_config
    from .io import read_trajectory, trajectory_length
    from .io.atomic import atomic_write, atomic_write_text

    if not (out / CONFIG_FILE).is_file():
        raise UsageError(f"{str(out)!r} is not a warplane run directory ({CONFIG_FILE} is missing)")
    config = load_config(out / CONFIG_FILE)
    for name in (THERMO_FILE, TRAJECTORY_FILE):
        if not (out / name).is_file():
            raise UsageError(f"{str(out)!r} has no {name}")
    thermo = read_thermo(out / THERMO_FILE)
    if not thermo or thermo["time"].size == 0:
        raise UsageError(f"{out / THERMO_FILE} has no rows")
    t_end = float(thermo["time"][-1])
    if t_min is None:
        t_min = 0.5 * t_end
    if t_min > t_end:
        raise UsageError(f"--t-min {t_min:g} is beyond the end of the run (t = {t_end:g})")
    adir = out / ANALYSIS_DIR
    adir.mkdir(exist_ok=True)

    # Phi(t): the device-reduced series of thermo.csv (eq. def-phi)
    phi_mean = time_average(thermo["time"], thermo["order_parameter"], t_min)
    _write_csv(adir / "order_parameter.csv", {k: thermo[k] for k in ("step", "time", "order_parameter",
                                                                      "order_parameter_y")})
    plot_order_parameter(out / THERMO_FILE, adir / "order_parameter.png", title=config.run.name)

    # profiles and C_yy: one pass over the stored frames
    p = config.params
    prof = Profiles(p.L, strip_width=p.sigma, mass=p.mass, t_min=t_min)
    corr = VelocityCorrelation(cell_size=2.0 * p.sigma)
    from tqdm import tqdm

    n_frames = trajectory_length(out / TRAJECTORY_FILE)
    for snap in tqdm(read_trajectory(out / TRAJECTORY_FILE), total=n_frames, disable=quiet, unit="frame",
                     desc="analyze", file=sys.stderr):
        if prof.accumulate(snap):
            corr.accumulate(snap)
    if prof.n_frames == 0:
        raise UsageError(f"no trajectory frame has t >= {t_min:g}; lower --t-min")
    _write_csv(adir / "profiles.csv", prof.as_dict())
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), constrained_layout=True)
    prof.plot(axes)
    fig.suptitle(f"{config.run.name}: strip profiles, t >= {t_min:g} ({prof.n_frames} frames)")
    _save_png(fig, adir / "profiles.png")

    summary = {"run": config.run.name, "t_min": t_min, "t_end": t_end, "frames_averaged": prof.n_frames,
               "order_parameter_mean": phi_mean}
    try:
        _write_csv(adir / "velocity_correlation.csv",
                   {"lag": corr.lags, "C_yy_x": corr.along_x, "C_yy_y": corr.along_y})
        with atomic_write(adir / "velocity_correlation.npz", "wb") as fh:
            np.savez(fh, map=corr.map, x=corr.x, y=corr.y, lags=corr.lags, along_x=corr.along_x,
                     along_y=corr.along_y)
        fig, ax = plt.subplots(figsize=(5, 3.5), constrained_layout=True)
        corr.plot(ax)
        ax.set_title(f"{config.run.name}: $C_{{yy}}$, t >= {t_min:g}")
        _save_png(fig, adir / "velocity_correlation.png")
        summary.update(correlation_first_zero_x=corr.first_zero_x, correlation_first_zero_y=corr.first_zero_y)
    except ValueError as err:  # e.g. a field with v = 0 everywhere
        _warn(f"no velocity correlation: {err}")
    summary = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in summary.items()}
    atomic_write_text(adir / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def cmd_analyze(args) -> int:
    out = Path(args.dir)
    summary = analyze_run(out, args.t_min, quiet=args.quiet)
    _say(args.quiet, f"warplane: {summary['run']}: mean Phi over t >= {summary['t_min']:g} = "
                     f"{summary['order_parameter_mean']:.3f} ({summary['frames_averaged']} frames); "
                     f"files in {out / ANALYSIS_DIR}")
    return EXIT_OK


def bench(device: str = "cpu", sizes: Sequence[float] = (40.0, 80.0), steps: int = 2000, quiet: bool = True,
          seed: int = 0) -> list[dict]:
    """Time ``sim.run(steps)`` at density 1, V0 = 4, a_y/a_x = 1 for each box side in ``sizes``
    (L = 40, 80: N = 1600, 6400), after a warm-up run; returns one dict per size."""
    from .params import Params
    from .simulation import Simulation

    results = []
    for L in sizes:
        p = Params(L=float(L), density=1.0, V0=4.0, friction_ratio=1.0, init_steps=200)
        sim = Simulation(p, device=device, seed=seed)
        sim.run(max(200, steps // 10))  # warm-up: kernel compile, neighbour-list growth, graph capture
        sim.thermo()
        t0 = time.perf_counter()
        sim.run(steps)
        sim.thermo()  # synchronises the device
        wall = time.perf_counter() - t0
        row = {"L": float(L), "N": p.N, "device": sim.device, "precision": sim.precision, "steps": steps,
               "seconds": wall, "steps_per_s": steps / wall, "particle_steps_per_s": steps * p.N / wall}
        results.append(row)
        _say(quiet, f"N = {p.N:6d} (L = {L:g}) on {sim.device} ({sim.precision}): {row['steps_per_s']:10.1f} steps/s, "
                    f"{row['particle_steps_per_s']:.3e} particle-steps/s")
    return results


def _bench_min_particles() -> int:
    """The smallest even perfect square N whose box (L = sqrt(N), density 1) holds the default run."""
    from .config import check_run_limits
    from .params import Params

    k = 2
    while True:
        try:
            check_run_limits(Params(L=float(k), init_steps=0), 0.4)
            return k * k
        except ValueError:
            k += 2


def cmd_bench(args) -> int:
    if args.steps < 1:
        raise UsageError(f"--steps must be an integer >= 1, got {args.steps}")
    n_min = _bench_min_particles()
    sizes = [math.sqrt(n) for n in args.N]
    for n, L in zip(args.N, sizes):
        if not float(L).is_integer() or n % 2 or n < n_min:
            raise UsageError(f"--N values must be even perfect squares >= {n_min} (density 1, box side "
                             f"L = sqrt(N) >= {math.sqrt(n_min):g}), got {n}")
    _check_device(args.device)
    rows = bench(args.device, sizes, args.steps, quiet=False)
    if args.csv:
        from .io.atomic import atomic_write

        with atomic_write(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return EXIT_OK


def _sweep_config_path(args) -> tuple[Path, Path | None]:
    """(configuration file, directory given for --resume or None)."""
    if args.config is None:
        if not (args.resume and args.out):
            raise UsageError("give a sweep configuration (TOML), or --resume with --out DIR")
        return Path(args.out) / "sweep.toml", Path(args.out)
    path = Path(args.config)
    if args.resume and not path.is_file():
        return path / "sweep.toml", path
    if path.is_dir():
        if not args.resume:
            raise UsageError(f"{str(path)!r} is a directory; to continue the sweep stored there use "
                             f"'warplane sweep --resume {path}'")
        return path / "sweep.toml", path
    return path, None


def cmd_sweep(args) -> int:
    import json
    from contextlib import nullcontext

    from .simulation import SimulationError
    from .sweep import CHECKPOINT_DIR, POINTS_DIR, SweepConfig, run_sweep
    from .sweep_dask import connect, parse_scheduler, scheduler_summary

    path, resume_dir = _sweep_config_path(args)
    if resume_dir is not None and not path.is_file():
        raise UsageError(f"{str(resume_dir)!r} holds no sweep to resume (sweep.toml is missing)")
    config = SweepConfig.load(path)
    for w in config.warnings:
        _warn(w)
    if args.device is not None:
        config = config.replace_run(device=args.device)
    if args.workers is not None:
        if args.workers < 1:
            raise UsageError(f"--workers must be an integer >= 1, got {args.workers}")
        config = config.replace_run(workers=args.workers)
    what = "run key 'scheduler'"
    if args.scheduler is not None:
        try:
            parse_scheduler(args.scheduler, "--scheduler")
        except ValueError as err:
            raise UsageError(str(err)) from None
        config = config.replace_run(scheduler=args.scheduler.strip())
        what = "--scheduler"
    spec = parse_scheduler(config.run.scheduler, what)
    out = Path(args.out) if args.out else (resume_dir or Path("runs") / config.run.name)
    if spec is None or spec.kind == "local":    # elsewhere the workers' devices count (checked there)
        _check_device(config.run.device)
    rc = config.run
    n = len(config.points())
    per_batch = 1 if rc.device == "cpu" else rc.replicas_per_batch
    if rc.device != "cpu" and rc.thermo_every % _graph_block():
        _warn(f"thermo_every = {rc.thermo_every} not a multiple of {_graph_block()}: steps between samples run "
              "outside captured CUDA graphs (slower)")
    how = ("one Simulation per point" if per_batch == 1
           else f"Ensemble batches of up to {per_batch} replicas per box size")
    if rc.device == "cpu" and rc.workers > 1 and spec is None:
        how += f", {rc.workers} worker processes"
    if spec is not None:
        how += f", {scheduler_summary(spec)}" + (" (all workers on this one device)"
                                                  if spec.kind == "local" and rc.device != "cpu" else "")
    _say(args.quiet, f"warplane: {rc.name}: {n} state points x {rc.steps} steps (t = {rc.steps * config.params.dt:g}, "
                     f"averages from t = {rc.average_from:g}) on {rc.device}, {how}; results in {out / POINTS_DIR}")
    with _StopFlag() as stop:
        try:
            with _dt_warning_shown(), (connect(spec, rc.device, what) if spec is not None else nullcontext()) as client:
                summary = run_sweep(config, out, progress=not args.quiet, overwrite=args.overwrite,
                                    resume=args.resume, should_stop=lambda: stop.signum is not None, client=client)
        except SimulationError as err:
            print(f"warplane: error: the simulation failed at step {err.step}: {err}\nwarplane: the finished "
                  f"points are kept in {out / POINTS_DIR}; fix the configuration (e.g. a smaller dt) and start "
                  f"again", file=sys.stderr, flush=True)
            return EXIT_RUN
    done = len(summary["computed"]) + len(summary["skipped"]) + len(summary["failed"])
    if summary["skipped"]:
        _say(args.quiet, f"warplane: {len(summary['skipped'])} point(s) were already done and were skipped")
    for key in summary["failed"]:
        record = json.loads((out / POINTS_DIR / f"{key}.json").read_text(encoding="utf-8"))
        print(f"warplane: error: {record['error']} (recorded as failed in "
              f"{out / POINTS_DIR / (key + '.json')}; delete that file to compute it again)", file=sys.stderr, flush=True)
    for key, why in summary["lost"].items():
        print(f"warplane: error: state point {key} was not computed: {why}", file=sys.stderr, flush=True)
    if summary["lost"]:
        print(f"warplane: {done} of {summary['total']} points done and stored; {len(summary['lost'])} lost; run "
              f"the same command again (or 'warplane sweep --resume {out}') to compute the rest", file=sys.stderr,
              flush=True)
        return EXIT_RUN
    if summary["interrupted"]:
        name = signal.Signals(stop.signum).name if stop.signum is not None else "an interrupt"
        kept = any((out / CHECKPOINT_DIR).glob("*.npz"))
        held = f"; the point(s) in progress are checkpointed in {out / CHECKPOINT_DIR}" if kept else ""
        print(f"warplane: interrupted by {name}: {done} of {summary['total']} points done and stored{held}; "
              f"continue with the same command (or 'warplane sweep --resume {out}')", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    _say(args.quiet, f"warplane: {rc.name}: {len(summary['computed'])} point(s) computed in "
                     f"{summary['wall_seconds']:.1f} s, {done} of {summary['total']} done"
                     + (f" ({len(summary['failed'])} failed)" if summary["failed"] else "")
                     + f"; draw the phase diagram with 'warplane phase-diagram {out}'")
    return EXIT_RUN if summary["failed"] else EXIT_OK


def cmd_phase_diagram(args) -> int:
    from .sweep import relabel_points, write_phase_diagram

    out = Path(args.dir)
    if not out.is_dir():
        raise UsageError(f"sweep directory {str(out)!r} does not exist")
    if args.relabel:
        changed = relabel_points(out)
        for key, old, new in changed:
            _say(args.quiet, f"warplane: relabelled {key}: {old} -> {new}" if old != new
                 else f"warplane: updated {key} (phase {new})")
        _say(args.quiet, f"warplane: {len(changed)} point file(s) rewritten by this version's classification")
    info = write_phase_diagram(out, args.output)
    if info["expected"] is not None and info["points"] < info["expected"]:
        _warn(f"the sweep is incomplete: {info['points']} of {info['expected']} state points are done")
    if info["max_seeds"] > 1:
        _say(args.quiet, "warplane: several seeds per state point: Phi, Phi_y and u_d are seed averages "
                         "(column n_seeds), phase is the majority label (column phases lists all)")
    _say(args.quiet, f"warplane: wrote {info['csv']} ({info['rows']} rows from {info['points']} point files) and "
                     + ", ".join(str(f) for f in info["figures"]))
    return EXIT_OK


# ------------------------------------------------------------------------------------ parser
def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _count(text: str) -> int:
    """An integer >= 1 (a stride, a frame rate, a number of steps to time)."""
    value = _positive_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


_QUIET_HELP = "no progress bar or progress messages (warnings and errors are still printed)"


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="warplane",
        description="Oppositely driven binary mixture in 2D (Ikeda, Wada & Hayakawa, EPL 99, 68005, 2012).",
        epilog="Exit codes: 0 ok, 1 file-system error, 2 usage/configuration error, 3 simulation failure, "
               "130 interrupted. Details: docs/cli.md")
    parser.add_argument("--version", action="version", version=f"warplane {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("run", help="run a simulation from a TOML configuration (default: a lane-formation example)")
    p.add_argument("config", nargs="?", help="run configuration (TOML); default: built-in lane example")
    p.add_argument("--out", "-o", help="output directory (default: runs/<name>)")
    p.add_argument("--overwrite", action="store_true", help="replace the warplane files of an existing output directory")
    p.add_argument("--device", help="'cpu' or 'cuda:0' (overrides [run] device)")
    p.add_argument("--seed", type=_positive_int, help="seed of the initial protocol (overrides [run] seed)")
    p.add_argument("--steps", type=_positive_int, help="number of steps (overrides [run] steps / t_end)")
    p.add_argument("--name", help="run name (overrides [run] name)")
    p.add_argument("--quiet", "-q", action="store_true", help=_QUIET_HELP)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("resume", help="continue an interrupted run from its checkpoint")
    p.add_argument("dir", help="run directory")
    p.add_argument("--steps", type=_positive_int, help="new total number of steps (extends a finished run)")
    p.add_argument("--device", help="device to continue on (bit-for-bit continuation only on the same device)")
    p.add_argument("--quiet", "-q", action="store_true", help=_QUIET_HELP)
    p.set_defaults(func=cmd_resume)

    p = sub.add_parser("movie", help="render a run's trajectory to an MP4")
    p.add_argument("dir", help="run directory")
    p.add_argument("--output", help=f"movie file (default: DIR/{MOVIE_FILE})")
    p.add_argument("--fps", type=_count, help="frames per second, 1 to 120 (default: [run] movie_fps)")
    p.add_argument("--stride", type=_count, help="use every n-th trajectory frame, n >= 1 (default: from "
                                                  "[run] movie_every)")
    p.add_argument("--quiet", "-q", action="store_true", help=_QUIET_HELP)
    p.set_defaults(func=cmd_movie)

    p = sub.add_parser("analyze", help="Phi(t), profiles and C_yy of a run into files and PNGs")
    p.add_argument("dir", help="run directory")
    p.add_argument("--t-min", type=float, default=None, dest="t_min",
                   help="average over t >= T_MIN (default: the second half of the run)")
    p.add_argument("--quiet", "-q", action="store_true", help=_QUIET_HELP)
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("bench", help="time the engine at N = 1600 and 6400")
    p.add_argument("--device", default="cpu", help="'cpu' (default), 'cuda' or 'cuda:N'")
    p.add_argument("--steps", type=_count, default=2000, help="steps timed per size, >= 1 (default: 2000)")
    p.add_argument("--N", type=_positive_int, nargs="+", default=[1600, 6400], help="particle numbers (even squares)")
    p.add_argument("--csv", help="also write the results to this CSV file")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("sweep", help="run a grid of state points (V0, a_y/a_x, ...): one result file per point")
    p.add_argument("config", nargs="?", help="sweep configuration (TOML); with --resume also a sweep directory")
    p.add_argument("--out", "-o", help="sweep directory (default: runs/<name>)")
    p.add_argument("--device", help="'cpu' or 'cuda:0' (overrides [run] device)")
    p.add_argument("--overwrite", action="store_true", help="delete the sweep files of DIR and start again")
    p.add_argument("--workers", type=int, default=None,
                   help="CPU: state points computed at once in that many processes (overrides [run] workers)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the points on Dask: tcp://HOST:PORT (a running scheduler), local:N (N local worker "
                        "processes) or local-cuda (one worker per GPU); 'none': in this process (overrides "
                        "[run] scheduler; needs pip install -e \".[dask]\")")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep stored in DIR (DIR/sweep.toml); refused when there is none")
    p.add_argument("--quiet", "-q", action="store_true", help=_QUIET_HELP)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("phase-diagram", help="Fig. 4 and phase_diagram.csv from a sweep directory")
    p.add_argument("dir", help="sweep directory")
    p.add_argument("--output", help="figure file, .png or .pdf (default: DIR/phase_diagram.png)")
    p.add_argument("--relabel", action="store_true",
                   help="first recompute each point's phase and averages from its stored series with this "
                        "version's criteria (rewrites the point .json files that change)")
    p.add_argument("--quiet", "-q", action="store_true", help=_QUIET_HELP)
    p.set_defaults(func=cmd_phase_diagram)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``warplane`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help / usage errors
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    old_handlers = {}
    for sig in (signal.SIGINT, signal.SIGTERM):   # both stop at once, with the message below (exit 130)
        try:
            old_handlers[sig] = signal.signal(sig, _raise_interrupted)
        except ValueError:  # not the main thread
            pass
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return int(args.func(args))
    except NotAvailableError as err:
        print(f"warplane: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as err:
        print(f"warplane: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as err:
        print(f"warplane: error: {err}", file=sys.stderr)
        return EXIT_IO
    except KeyboardInterrupt as exc:
        print(f"warplane: interrupted by {_signal_name(exc)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        for sig, old in old_handlers.items():
            signal.signal(sig, old)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Python warnings during a command (a stale sweep checkpoint, ...) as ``warplane: warning: ...``."""
    _warn(str(message))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
