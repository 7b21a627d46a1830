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
import signal
import sys
import time
import warnings
from pathlib import Path
from typing import Sequence

from .io.thermo import read_thermo  # noqa: F401  (warplane.cli.read_thermo)
from .plan import plan_for
from .rundir import (ANALYSIS_DIR, ANALYSIS_FILES, CHECKPOINT_FILE, CONFIG_FILE, EXIT_INTERRUPTED,  # noqa: F401
                     EXIT_IO, EXIT_OK, EXIT_RUN, EXIT_USAGE, MOVIE_FILE, PHI_PLOT_FILE, RUN_FILES, THERMO_FILE,
                     TRAJECTORY_FILE, NotAvailableError, UsageError, _check_resumable, _clear_run_directory,
                     _execute, _finish_outputs, _Frames, _graph_block, _prepare_resume, _remove_leftovers, _Run,
                     _run_directory_check, _say, _signal_name, _StopFlag, _simulation_error_message, _thermo_rows,
                     _ThermoCSV, _truncate_thermo, _warn, analyze_run, make_movie, plot_order_parameter)
from .validation import require_int_text


# ------------------------------------------------------------------------------------ signals
class _Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM outside the run loop (loading, the end-of-run movie, `warplane movie` ...):
    raised at once, so that writers in progress remove their temporary files on the way out."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_interrupted(signum, frame):
    raise _Interrupted(signum)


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
                          skin=rc.skin, should_stop=should_stop, sort_every=rc.sort_every)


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


def _cuda_here() -> bool:
    """Whether this process has a CUDA device (a sweep's workers may have one where it has none)."""
    import warp as wp

    from . import _warp

    _warp.init()
    return wp.is_cuda_available()


def cmd_resume(args) -> int:
    """Continue a run.  Every check (configuration, checkpoint, files, device, the simulation built)
    passes before anything in the run directory is changed: a refused resume leaves it as it was."""
    from .simulation import Simulation

    out = Path(args.dir)
    config, state, step = _check_resumable(out, args.steps, args.device)
    rc = config.run
    sim = None
    if step < rc.steps or args.device is not None:
        _check_device(rc.device)
    if step < rc.steps:
        with _dt_warning_shown():
            sim = Simulation.from_state_dict(state, device=rc.device)
    # every check passed: now the directory may change
    _prepare_resume(out, config, step, args.quiet)
    if sim is None:
        _say(args.quiet, f"warplane: {rc.name} is already complete ({step} steps)")
        missing_outputs = ((rc.plot and not (out / PHI_PLOT_FILE).exists())
                           or (rc.movie and not (out / MOVIE_FILE).exists()))
        return _finish_outputs(out, config, args.quiet, step=step) if missing_outputs else EXIT_OK
    _say(args.quiet, f"warplane: resuming {rc.name} at step {step} (t = {sim.time:g}) of {rc.steps}")
    with _StopFlag() as stop:
        return _execute(out, config, sim, resume=True, quiet=args.quiet, stop=stop)


def cmd_movie(args) -> int:
    out = Path(args.dir)
    if not (out / CONFIG_FILE).is_file():
        raise UsageError(f"{str(out)!r} is not a warplane run directory ({CONFIG_FILE} is missing)")
    path = make_movie(out, quiet=args.quiet, path=Path(args.output) if args.output else None, fps=args.fps,
                      stride=args.stride)
    _say(args.quiet, f"warplane: wrote {path}")
    return EXIT_OK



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
    if args.csv:
        _check_writable(Path(args.csv), "--csv")     # before the benchmark, not after it
    rows = bench(args.device, sizes, args.steps, quiet=False)
    if args.csv:
        from .io.atomic import atomic_write

        with atomic_write(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return EXIT_OK


def _check_writable(path: Path, what: str) -> None:
    """OSError naming ``what`` and ``path`` unless a file can be written there (its directory exists and
    is writable, and ``path`` is not a directory)."""
    import os

    directory = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise OSError(f"cannot write {what} {str(path)!r}: it is a directory")
    if not directory.is_dir():
        raise OSError(f"cannot write {what} {str(path)!r}: the directory {str(directory)!r} does not "
                      f"exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OSError(f"cannot write {what} {str(path)!r}: the directory {str(directory)!r} is not "
                      f"writable")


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
    from .sweep.dask_runner import connect, parse_scheduler, scheduler_summary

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
    if (rc.device != "cpu" and rc.thermo_every % _graph_block() and _cuda_here()   # blocks: any step count
            and any(plan_for(config.params.replace(L=L).N, per_batch, rc.device).path == "graph"
                    for L in config.L)):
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
            with _dt_warning_shown(), (connect(spec, rc.device, what, quiet=args.quiet) if spec is not None
                                       else nullcontext()) as client:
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
def _int_argument(text: str, low: int) -> int:
    """An integer option >= low (:func:`warplane.validation.require_int_text`; argparse names the option)."""
    try:
        return require_int_text(None, text, low=low)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _positive_int(text: str) -> int:
    """An integer >= 0 (a seed, a number of steps)."""
    return _int_argument(text, 0)


def _count(text: str) -> int:
    """An integer >= 1 (a stride, a frame rate, a number of steps to time)."""
    return _int_argument(text, 1)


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
            shown: set[str] = set()     # each message once (a file read by two steps of a command)

            def show(message, *rest, **kw) -> None:
                if str(message) not in shown:
                    shown.add(str(message))
                    _show_warning(message, *rest, **kw)

            warnings.showwarning = show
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
