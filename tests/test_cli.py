"""The ``warplane`` command line: configs, outputs, exact resume, failures and exit codes."""

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import warplane as wl
from warplane import cli
from warplane.engine import Engine
from warplane.config import DEFAULT_CONFIG, config_from_dict, default_config, load_config
from warplane.io import checkpoint as checkpoint_module
from warplane.io import read_checkpoint, read_log, read_trajectory

from reference import simple_order_parameter

SMALL = {"L": 12.0, "V0": 4.0, "friction_ratio": 1.0, "init_steps": 200}
RUN = {"steps": 2000, "trajectory_every": 100, "thermo_every": 50, "checkpoint_every": 500,
       "movie": False, "plot": False}


def write_config(path: Path, params=None, run=None, extra: str = "") -> Path:
    from warplane.config import _toml_value

    lines = ["[params]"] + [f"{k} = {_toml_value(v)}" for k, v in (SMALL if params is None else params).items()]
    lines += ["[run]"] + [f"{k} = {_toml_value(v)}" for k, v in (RUN if run is None else run).items()]
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


def run_main(args, capsys):
    code = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err


def same_run_outputs(a: Path, b: Path, thermo_rtol: float = 0.0) -> None:
    """Bit-for-bit equal trajectories and final states of two run directories, and thermo series equal
    bit for bit (``thermo_rtol = 0``, the CPU) or to ``thermo_rtol`` (CUDA: the thermo sums are float64
    atomic adds, whose order, and so whose last bit, varies from launch to launch)."""
    if thermo_rtol == 0.0:
        assert (a / "thermo.csv").read_text() == (b / "thermo.csv").read_text()
    else:
        ha, hb = cli.read_thermo(a / "thermo.csv"), cli.read_thermo(b / "thermo.csv")
        assert ha.keys() == hb.keys() and np.array_equal(ha["step"], hb["step"])
        for k in ha:
            np.testing.assert_allclose(ha[k], hb[k], rtol=thermo_rtol, atol=0, err_msg=k)
    ta, tb = list(read_trajectory(a / "trajectory.gsd")), list(read_trajectory(b / "trajectory.gsd"))
    assert [s.step for s in ta] == [s.step for s in tb]
    for sa, sb in zip(ta, tb):
        for name in ("positions", "velocities", "species", "images"):
            assert np.array_equal(getattr(sa, name), getattr(sb, name)), (sa.step, name)
    la, lb = read_log(a / "trajectory.gsd"), read_log(b / "trajectory.gsd")
    assert la.keys() == lb.keys()
    for k in la:     # the trajectory's log holds the thermo values: the same tolerance as thermo.csv
        np.testing.assert_allclose(la[k], lb[k], rtol=thermo_rtol, atol=0, err_msg=k)
    sa, _ = read_checkpoint(a / "checkpoint.npz")
    sb, _ = read_checkpoint(b / "checkpoint.npz")
    for k in sa:
        assert np.array_equal(sa[k], sb[k]) if isinstance(sa[k], np.ndarray) else sa[k] == sb[k], k


# ------------------------------------------------------------------ configuration errors
BAD_CONFIGS = [
    ({"params": {**SMALL, "VO": 4.0}}, "unknown parameter(s) ['VO']; allowed: ['L', 'density'"),
    ({"run": {**RUN, "stpes": 10}}, "unknown key(s) ['stpes'] in [run]; allowed: ['steps'"),
    ({"extra": "[parms]\nL = 3\n"}, "unknown top-level key(s) ['parms']"),
    ({"params": {**SMALL, "V0": "fast"}}, "parameter 'V0' must be a number"),
    ({"run": {**RUN, "steps": 1.5}}, "run key 'steps' must be an integer"),
    ({"run": {**RUN, "movie": 1}}, "run key 'movie' must be true or false"),
    ({"run": {k: v for k, v in RUN.items() if k != "steps"}}, "exactly one of 'steps'"),
    ({"run": {**RUN, "t_end": 2.0}}, "exactly one of 'steps'"),
    ({"params": {**SMALL, "L": 11.0}}, "N = density * L^2 = 121 must be even"),
    ({"params": {**SMALL, "friction_ratio": -0.5}}, "parameter 'friction_ratio' must be >= 0"),
    ({"params": {**SMALL, "density": 1.5}}, "initial square lattice would have spacing"),
    ({"params": {**SMALL, "dt": 0.02}}, "parameter 'dt' must be in (0, 0.01]"),
    ({"run": {**RUN, "device": "gpu"}}, "run key 'device' must be 'cpu'"),
    ({"run": {**RUN, "trajectory_every": 0}}, "run key 'trajectory_every' must be an integer >= 1"),
    ({"extra": "this is = not toml ["}, "is not valid TOML"),
]


@pytest.mark.parametrize("case,message", BAD_CONFIGS)
def test_config_errors_exit_2_without_traceback(tmp_path, capsys, case, message):
    cfg = write_config(tmp_path / "bad.toml", case.get("params"), case.get("run"), case.get("extra", ""))
    out = tmp_path / "out"
    code, err = run_main(["run", cfg, "--out", out, "-q"], capsys)
    assert code == cli.EXIT_USAGE
    assert err.startswith("warplane: error:") and message in err, err
    assert not out.exists()


def test_missing_config_file_and_usage_errors(tmp_path, capsys):
    code, err = run_main(["run", tmp_path / "nope.toml", "--out", tmp_path / "o"], capsys)
    assert code == 2 and "does not exist" in err
    assert run_main([], capsys)[0] == 2
    assert run_main(["run", "--steps", "many"], capsys)[0] == 2
    assert run_main(["--help"], capsys)[0] == 0


def test_unavailable_device_is_a_usage_error(tmp_path, capsys):
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("CUDA is available here")
    cfg = write_config(tmp_path / "c.toml")
    code, err = run_main(["run", cfg, "--out", tmp_path / "o", "--device", "cuda:0", "-q"], capsys)
    assert code == 2 and "CUDA is not available" in err


def test_default_config_is_the_lane_example():
    cfg = default_config()
    assert (cfg.params.N, cfg.params.V0, cfg.params.friction_ratio) == (1600, 4.0, 1.0)
    assert cfg.run.steps == round(DEFAULT_CONFIG["run"]["t_end"] / cfg.params.dt)


def test_config_toml_round_trip(tmp_path):
    cfg = config_from_dict({"params": SMALL, "run": {**RUN, "movie_every": 300, "precision": "float32"}})
    (tmp_path / "c.toml").write_text(cfg.to_toml())
    back = load_config(tmp_path / "c.toml")
    assert back.params == cfg.params and back.run == cfg.run
    assert back.run.movie_stride == 3


# ------------------------------------------------------------------ successful runs and exact resume
def test_run_writes_its_files(tmp_path, capsys):
    cfg = write_config(tmp_path / "lanes.toml", run={**RUN, "plot": True})
    out = tmp_path / "out"
    code, err = run_main(["run", cfg, "--out", out, "--quiet"], capsys)
    assert code == 0
    assert "step/s" not in err  # --quiet: no progress bar
    assert {p.name for p in out.iterdir()} >= {"config.toml", "trajectory.gsd", "thermo.csv", "checkpoint.npz",
                                               "order_parameter.png"}
    thermo = cli.read_thermo(out / "thermo.csv")
    assert np.array_equal(thermo["step"], np.arange(0, 2001, 50))
    frames = list(read_trajectory(out / "trajectory.gsd"))
    assert [s.step for s in frames] == list(range(0, 2001, 100))
    # thermo.csv's Phi at the trajectory's frames is eq. def-phi of those frames (independent numpy)
    for snap in (frames[0], frames[-1]):
        row = np.flatnonzero(thermo["step"] == snap.step)[0]
        assert thermo["order_parameter"][row] == pytest.approx(simple_order_parameter(snap, 12), abs=1e-9)
    assert read_checkpoint(out / "checkpoint.npz")[0]["step"] == 2000
    assert load_config(out / "config.toml").params == wl.Params(**SMALL)
    assert (out / "order_parameter.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_dt_warning_is_surfaced(tmp_path, capsys):
    cfg = write_config(tmp_path / "c.toml", {**SMALL, "dt": 0.006}, {**RUN, "steps": 200})
    code, err = run_main(["run", cfg, "--out", tmp_path / "o", "-q"], capsys)
    assert code == 0
    assert "warplane: warning: dt = 0.006 is large" in err


class _Crash(BaseException):
    """Stands for the process being killed (not caught by main)."""


def test_crash_then_resume_matches_straight_run(tmp_path, capsys, monkeypatch):
    """Killed after the checkpoint at 1000 with frames up to 1300 on disk: resume drops the frames and
    rows past the checkpoint and continues bit for bit."""
    cfg = write_config(tmp_path / "c.toml")
    straight, crashed = tmp_path / "straight", tmp_path / "crashed"
    assert run_main(["run", cfg, "--out", straight, "-q"], capsys)[0] == 0

    original = Engine._advance      # the run loop advances to each event with one call

    def crash_after_1300(self, steps):
        if self.step >= 1300:
            raise _Crash()
        return original(self, steps)

    monkeypatch.setattr(Engine, "_advance", crash_after_1300)
    with pytest.raises(_Crash):
        cli.main(["run", str(cfg), "--out", str(crashed), "-q"])
    monkeypatch.undo()
    capsys.readouterr()
    assert read_checkpoint(crashed / "checkpoint.npz")[0]["step"] == 1000
    assert [s.step for s in read_trajectory(crashed / "trajectory.gsd")][-1] == 1300

    code, err = run_main(["resume", crashed, "-q"], capsys)
    assert code == 0, err
    same_run_outputs(straight, crashed)


def test_extend_finished_run(tmp_path, capsys):
    cfg = write_config(tmp_path / "c.toml")
    straight, extended = tmp_path / "straight", tmp_path / "extended"
    assert run_main(["run", cfg, "--out", straight, "-q"], capsys)[0] == 0
    assert run_main(["run", cfg, "--out", extended, "--steps", "1200", "-q"], capsys)[0] == 0
    code, err = run_main(["resume", extended], capsys)
    assert code == 0 and "already complete" in err
    assert run_main(["resume", extended, "--steps", "2000", "-q"], capsys)[0] == 0
    same_run_outputs(straight, extended)


# ------------------------------------------------------------------ failures
def test_existing_output_directory(tmp_path, capsys):
    cfg = write_config(tmp_path / "c.toml", run={**RUN, "steps": 100})
    out = tmp_path / "out"
    assert run_main(["run", cfg, "--out", out, "-q"], capsys)[0] == 0
    (out / "notes.txt").write_text("mine")
    code, err = run_main(["run", cfg, "--out", out, "-q"], capsys)
    assert code == 2 and "already exists" in err and "--overwrite" in err and "warplane resume" in err
    assert run_main(["run", cfg, "--out", out, "-q", "--overwrite", "--seed", "5"], capsys)[0] == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert read_checkpoint(out / "checkpoint.npz")[0]["seeds"] == [5]


def test_default_output_directory_is_runs_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = write_config(tmp_path / "mylanes.toml", run={**RUN, "steps": 100})
    assert run_main(["run", cfg, "-q"], capsys)[0] == 0
    assert (tmp_path / "runs" / "mylanes" / "checkpoint.npz").is_file()


def test_simulation_error_keeps_last_good_checkpoint(tmp_path, capsys, monkeypatch):
    cfg = write_config(tmp_path / "c.toml")
    out = tmp_path / "out"
    original = Engine._advance      # the run loop advances to each event with one call

    def nan_at_1200(self, steps):
        if self.step <= 1200 < self.step + steps:
            original(self, 1200 - self.step)
            raise wl.SimulationError("simulation went bad at step 1200: a position became NaN", 1200)
        return original(self, steps)

    monkeypatch.setattr(Engine, "_advance", nan_at_1200)
    code, err = run_main(["run", cfg, "--out", out, "-q"], capsys)
    monkeypatch.undo()
    assert code == cli.EXIT_RUN
    assert "failed at step 1200" in err and "last good checkpoint (step 1000)" in err and "smaller dt" in err
    assert read_checkpoint(out / "checkpoint.npz")[0]["step"] == 1000
    # the kept checkpoint is usable
    assert run_main(["resume", out, "-q"], capsys)[0] == 0


def test_overlapping_particles_fail_with_exit_3(tmp_path, capsys, monkeypatch):
    """A real blow-up: two particles 0.1 sigma apart (huge WCA force) with a tiny skin."""
    params = wl.Params(**SMALL)
    snap = wl.Simulation(params, seed=0).snapshot()
    snap.positions[1] = snap.positions[0] + [0.1, 0.0]

    def bad_start(config, quiet):
        return wl.Simulation.from_snapshot(config.params, snap, skin=0.01)

    monkeypatch.setattr(cli, "_make_simulation", bad_start)
    cfg = write_config(tmp_path / "c.toml")
    code, err = run_main(["run", cfg, "--out", tmp_path / "out", "-q"], capsys)
    assert code == cli.EXIT_RUN
    assert "warplane: error: the simulation failed at step" in err and "Hint" in err
    assert read_checkpoint(tmp_path / "out" / "checkpoint.npz")[0]["step"] == 0


def test_disk_error_keeps_previous_checkpoint(tmp_path, capsys, monkeypatch):
    cfg = write_config(tmp_path / "c.toml")
    out = tmp_path / "out"
    calls = []
    original = checkpoint_module._write_npz

    def full_disk_on_third(fh, arrays):
        calls.append(1)
        if len(calls) == 3:  # checkpoints at steps 0, 500, then 1000 fails half way
            fh.write(b"PK\x03\x04 partial")
            raise OSError(errno.ENOSPC, "No space left on device")
        original(fh, arrays)

    monkeypatch.setattr(checkpoint_module, "_write_npz", full_disk_on_third)
    code, err = run_main(["run", cfg, "--out", out, "-q"], capsys)
    monkeypatch.undo()
    assert code == cli.EXIT_IO
    assert "warplane: error:" in err and "No space left on device" in err and "left intact" in err
    assert read_checkpoint(out / "checkpoint.npz")[0]["step"] == 500
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_resume_errors(tmp_path, capsys):
    code, err = run_main(["resume", tmp_path / "nothing"], capsys)
    assert code == 2 and "does not exist" in err
    (tmp_path / "empty").mkdir()
    code, err = run_main(["resume", tmp_path / "empty"], capsys)
    assert code == 2 and "config.toml is missing" in err


# ------------------------------------------------------------------ signals (real processes)
def _start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "warplane.cli", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_rows(path: Path, rows: int, proc, timeout=120.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.is_file() and path.read_text().count("\n") > rows:
            return
        if proc.poll() is not None:
            raise AssertionError(f"run ended early: {proc.communicate()}")
        time.sleep(0.05)
    raise AssertionError("run did not progress")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_checkpoints_and_resume_is_exact(tmp_path, capsys, sig):
    run = {**RUN, "steps": 10_000_000, "checkpoint_every": 1_000_000, "trajectory_every": 500}
    cfg = write_config(tmp_path / "c.toml", run=run)
    out = tmp_path / "interrupted"
    proc = _start(["run", cfg, "--out", out], tmp_path)
    _wait_for_rows(out / "thermo.csv", 30, proc)
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    assert f"interrupted by {signal.Signals(sig).name} at step" in err and "warplane resume" in err
    if sig == signal.SIGINT:
        assert "step/s" in err  # progress bar without --quiet
    stopped = read_checkpoint(out / "checkpoint.npz")[0]["step"]
    assert stopped >= 1500
    total = (stopped // 1000 + 1) * 1000
    code, err = run_main(["resume", out, "--steps", total, "-q"], capsys)
    assert code == 0, err
    straight = tmp_path / "straight"
    assert run_main(["run", cfg, "--out", straight, "--steps", total, "-q"], capsys)[0] == 0
    same_run_outputs(straight, out)


def _last_thermo_step(path: Path) -> int:
    lines = [ln for ln in path.read_text().splitlines()[1:] if ln.count(",") >= 1]
    return int(lines[-2].split(",")[0]) if len(lines) >= 2 else -1  # the last line may be half written


@pytest.mark.slow
def test_sigkill_between_checkpoints_then_resume_is_exact(tmp_path, capsys):
    """A run killed outright (no handler runs: files end wherever the kill caught them) resumes from
    its last periodic checkpoint and ends bit for bit where an uninterrupted run ends."""
    run = {**RUN, "steps": 10_000_000, "checkpoint_every": 2000, "trajectory_every": 500}
    cfg = write_config(tmp_path / "c.toml", run=run)
    out = tmp_path / "killed"
    proc = _start(["run", cfg, "--out", out, "-q"], tmp_path)
    t0 = time.time()
    def ahead():
        ck = read_checkpoint(out / "checkpoint.npz")[0]["step"]
        return ck >= 2000 and _last_thermo_step(out / "thermo.csv") >= ck + 500

    try:
        while True:  # past a periodic checkpoint (not the one of step 0), and 500 steps beyond it
            assert proc.poll() is None, proc.communicate()
            assert time.time() - t0 < 180, "run did not progress"
            if (out / "checkpoint.npz").is_file() and (out / "thermo.csv").is_file() and ahead():
                os.kill(proc.pid, signal.SIGSTOP)     # freeze it, and look again: the run may have
                os.waitpid(proc.pid, os.WUNTRACED)    # reached the next checkpoint meanwhile
                if ahead():
                    break
                os.kill(proc.pid, signal.SIGCONT)
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.kill()
        proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    stopped = read_checkpoint(out / "checkpoint.npz")[0]["step"]
    assert stopped % 2000 == 0 and stopped >= 2000
    beyond = _last_thermo_step(out / "thermo.csv")
    assert beyond > stopped  # killed between checkpoints: the files ran ahead of the checkpoint
    total = stopped + 3000   # past the next checkpoint, which the killed run never wrote
    code, err = run_main(["resume", out, "--steps", total, "-q"], capsys)
    assert code == 0, err
    straight = tmp_path / "straight"
    assert run_main(["run", cfg, "--out", straight, "--steps", total, "-q"], capsys)[0] == 0
    same_run_outputs(straight, out)


def test_console_script_user_error_has_no_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "warplane.cli", "run", str(tmp_path / "missing.toml")],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2
    assert "warplane: error: configuration file" in proc.stderr and "Traceback" not in proc.stderr


# ------------------------------------------------------------------ bench
def test_bench_small(capsys):
    rows = cli.bench("cpu", sizes=[10.0], steps=200)
    assert rows[0]["N"] == 100 and rows[0]["steps_per_s"] > 0
    assert run_main(["bench", "--N", "100", "--steps", "100"], capsys)[0] == 0
    assert run_main(["bench", "--N", "101"], capsys)[0] == 2


def test_bench_checks_its_csv_file_before_the_benchmark(tmp_path, capsys, monkeypatch):
    def no_bench(*a, **k):
        raise AssertionError("the benchmark ran")

    monkeypatch.setattr(cli, "bench", no_bench)
    for path, why in ((tmp_path / "missing" / "b.csv", "does not exist"), (tmp_path, "is a directory")):
        code, err = run_main(["bench", "--N", "100", "--steps", "10", "--csv", path], capsys)
        assert code == cli.EXIT_IO and f"warplane: error: cannot write --csv {str(path)!r}" in err and why in err, err


# ------------------------------------------------------------------ movie, analyze, examples
@pytest.mark.slow
def test_movie_and_analyze(tmp_path, capsys):
    cfg = write_config(tmp_path / "c.toml", run={**RUN, "steps": 1000, "trajectory_every": 250, "movie": True,
                                                   "plot": True})
    out = tmp_path / "out"
    code, err = run_main(["run", cfg, "--out", out, "-q"], capsys)
    assert code == 0, err
    movie = (out / "movie.mp4").read_bytes()
    assert movie[4:8] == b"ftyp"  # an MP4 container
    code, err = run_main(["movie", out, "--output", out / "again.gif", "--stride", "2", "-q"], capsys)
    assert code == 0 and (out / "again.gif").read_bytes()[:3] == b"GIF"
    # both movies hold, frame by frame, the renders of the trajectory's frames (all; every 2nd)
    import imageio.v3 as iio
    from warplane.render import FrameRenderer

    from reference import assert_frames_are_their_renders

    traj = list(read_trajectory(out / "trajectory.gsd"))
    assert [s.step for s in traj] == [0, 250, 500, 750, 1000]
    r = FrameRenderer(wl.Params(**SMALL))
    rendered = [r.render(s) for s in traj]
    assert_frames_are_their_renders(iio.imread(out / "movie.mp4", index=None), rendered)
    assert_frames_are_their_renders(iio.imread(out / "again.gif", index=None), rendered[::2])

    code, err = run_main(["analyze", out, "--t-min", "0.5", "-q"], capsys)
    assert code == 0, err
    a = out / "analysis"
    import json

    summary = json.loads((a / "summary.json").read_text())
    thermo = cli.read_thermo(out / "thermo.csv")
    late = thermo["time"] >= 0.5
    assert summary["order_parameter_mean"] == pytest.approx(thermo["order_parameter"][late].mean(), rel=1e-12)
    assert summary["frames_averaged"] == 3  # frames at t = 0.5, 0.75, 1.0
    prof = cli.read_thermo(a / "profiles.csv")  # plain CSV reader
    # strips of width sigma tile the box: the strip-averaged density is N / L^2 exactly
    assert prof["density"].mean() == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(prof["density_plus"] + prof["density_minus"], prof["density"], rtol=1e-12)
    with np.load(a / "velocity_correlation.npz") as corr:
        n = corr["map"].shape[0]
        assert corr["map"][n // 2, n // 2] == pytest.approx(1.0)  # C_yy(0, 0) = 1 by normalisation
    for name in ("order_parameter.png", "profiles.png", "velocity_correlation.png"):
        assert (a / name).read_bytes()[:4] == b"\x89PNG"

    code, err = run_main(["analyze", out, "--t-min", "50"], capsys)
    assert code == 2 and "beyond the end of the run" in err
    code, err = run_main(["movie", tmp_path], capsys)
    assert code == 2 and "not a warplane run directory" in err


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[1] / "examples").glob("*.toml")),
                         ids=lambda p: p.name)
def test_examples_are_valid(path):
    cfg = load_config(path)
    assert cfg.run.steps > 0 and cfg.run.name == path.stem


def test_lanes_example_is_the_default():
    example = load_config(Path(__file__).parents[1] / "examples" / "lanes.toml")
    assert example.params == default_config().params and example.run == default_config().run


def test_docs_list_every_config_key():
    from warplane.config import RUN_KEYS

    text = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    for key in RUN_KEYS + list(wl.Params().to_dict()):
        assert f"| `{key}` |" in text, key


def test_console_script_is_installed():
    import shutil

    exe = shutil.which("warplane") or str(Path(sys.executable).with_name("warplane"))
    if not Path(exe).is_file():
        pytest.skip("the warplane console script is not installed in this environment")
    proc = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("warplane ")


def test_thermo_truncation_drops_rows_after_checkpoint_and_cut_lines(tmp_path):
    path = tmp_path / "thermo.csv"
    path.write_text("step,time,order_parameter\n0,0.0,0.1\n100,0.1,0.2\n200,0.2,0.3\n300,0.3,0.4\n4")
    assert cli._truncate_thermo(path, 200) == 3
    assert path.read_text().splitlines() == ["step,time,order_parameter", "0,0.0,0.1", "100,0.1,0.2",
                                             "200,0.2,0.3"]
    path.write_text("step,time,order_parameter\n0,0.0,0.1\n100,0.1,0.2\n2")  # a line cut by a kill
    assert cli._truncate_thermo(path, 1000) == 2
