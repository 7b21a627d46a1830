"""The run directory of ``warplane run`` / ``resume`` / ``movie`` / ``analyze``: its files, the checks
before anything in it changes, the run loop with its writers (trajectory, thermo.csv, checkpoints),
leftovers of interrupted writes, and the outputs of a finished run (Phi(t) plot, movie, analysis).
The command line (argument parsing, the ``cmd_*`` functions) is :mod:`warplane.cli`.  No physics here.
"""

from __future__ import annotations

import csv
import math
import signal
import sys
import time
from pathlib import Path

from .io.thermo import ThermoCSV as _ThermoCSV
from .io.thermo import format_value as _fmt
from .io.thermo import read_thermo
from .io.thermo import thermo_rows as _raw_thermo_rows
from .io.thermo import truncate_thermo as _raw_truncate_thermo

#: Exit codes of the ``warplane`` command (docs/cli.md).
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




# ------------------------------------------------------------------------------------ commands


def _say(quiet: bool, *msg) -> None:
    if not quiet:
        print(*msg, file=sys.stderr, flush=True)


def _warn(message: str) -> None:
    print(f"warplane: warning: {message}", file=sys.stderr, flush=True)


def _signal_name(exc: BaseException) -> str:
    signum = getattr(exc, "signum", signal.SIGINT)
    return signal.Signals(signum).name


def _thermo_rows(path: Path, last_step: int) -> tuple[list, list, int]:
    """(header, rows up to last_step, rows in the file) of thermo.csv; a file that is not one is a usage error."""
    try:
        return _raw_thermo_rows(path, last_step)
    except ValueError as err:
        raise UsageError(str(err)) from None


def _truncate_thermo(path: Path, last_step: int) -> int:
    """Drop rows with step > last_step (written after the checkpoint); returns rows kept."""
    try:
        return _raw_truncate_thermo(path, last_step)
    except ValueError as err:
        raise UsageError(str(err)) from None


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
    from .plan import GRAPH_BLOCK

    return GRAPH_BLOCK


class _Run:
    """One run in a directory: the simulation, its writers and its bookkeeping."""

    def __init__(self, out: Path, config, sim, resume: bool, quiet: bool):
        from .io import GSDWriter

        self.out, self.config, self.sim, self.quiet = out, config, sim, quiet
        rc = config.run
        self.every = {"thermo": rc.thermo_every, "trajectory": rc.trajectory_every,
                      "checkpoint": rc.checkpoint_every}
        self.chunk = 200 if sim.device == "cpu" else 1000
        if sim.device != "cpu" and sim.engine.plan.path == "graph":  # the replica blocks run any step count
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
        from .progress import progress_bar
        from .triggers import Periodic

        sim = self.sim
        end = self.config.run.steps
        dt = self.config.params.dt
        bar = progress_bar(total=end, initial=sim.step, unit="step", disable=self.quiet, dynamic_ncols=True,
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



# ------------------------------------------------------------------------------------ resume
def _check_resumable(out: Path, steps: int | None, device: str | None):
    """The checks of ``warplane resume`` on the run directory, changing nothing: configuration,
    checkpoint, and trajectory/thermo files complete up to the checkpoint.  Returns (config with
    ``--steps``/``--device`` applied, the checkpoint's state dict, its step)."""
    from .config import load_config
    from .io import read_checkpoint
    from .io.trajectory import frame_steps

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
    if steps is not None:
        config = config.replace_run(steps=steps)
    if device is not None:
        config = config.replace_run(device=device)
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
    return config, state, step


def _prepare_resume(out: Path, config, step: int, quiet: bool) -> None:
    """Every resume check passed: remove leftovers, cut the trajectory and thermo.csv back to the
    checkpoint's step, write the configuration if it changed."""
    from .io import truncate_trajectory
    from .io.atomic import atomic_write_text

    _remove_leftovers(out, quiet)
    truncate_trajectory(out / TRAJECTORY_FILE, step)
    _truncate_thermo(out / THERMO_FILE, step)
    text = config.to_toml()
    if (out / CONFIG_FILE).read_text(encoding="utf-8") != text:
        atomic_write_text(out / CONFIG_FILE, text)


# ------------------------------------------------------------------------------------ outputs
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


def _save_png(fig, path: Path) -> None:
    """A pyplot figure as a PNG (:func:`warplane.render.save_figure`: atomic), then closed."""
    import matplotlib.pyplot as plt

    from .render import save_figure

    try:
        save_figure(fig, path, dpi=120)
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
    from .progress import progress_bar

    n_frames = trajectory_length(out / TRAJECTORY_FILE)
    for snap in progress_bar(read_trajectory(out / TRAJECTORY_FILE), total=n_frames, disable=quiet, unit="frame",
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


def plot_order_parameter(thermo_path: Path, png_path: Path, title: str = "") -> None:
    """Phi(t) (eq. def-phi, strips parallel to x; Phi_y too where recorded) from thermo.csv as a PNG,
    written atomically: :func:`warplane.render.figure_order_parameter` with the run's name as title."""
    from .io.atomic import atomic_write
    from .render import figure_order_parameter

    data = read_thermo(thermo_path)
    if "order_parameter" not in data or data["time"].size == 0:
        raise ValueError(f"{thermo_path} has no order_parameter rows")
    phi, labels = [data["order_parameter"]], [r"$\Phi$ (strips $\parallel x$)"]
    if "order_parameter_y" in data:
        phi.append(data["order_parameter_y"])
        labels.append(r"$\Phi_y$ (strips $\parallel y$)")
    fig = figure_order_parameter(data["time"], phi, labels=labels)
    fig.axes[0].set_title(title)
    with atomic_write(png_path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=120)
