"""Failure paths that used to hide or lose data: a movie that cannot be written, a refused
resume that changed the run, leftovers of killed writers, limits checked up front, messages naming
the file, and small things a user notices."""

import errno
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import warplane as wl
from warplane import cli
from warplane.engine import Engine
from warplane.config import config_from_dict, load_config
from warplane.io import read_checkpoint, read_trajectory

import test_cli
from test_cli import run_main

SMALL = {"L": 10.0, "V0": 4.0, "friction_ratio": 1.0, "init_steps": 100}
RUN = {"steps": 400, "trajectory_every": 100, "thermo_every": 50, "checkpoint_every": 200,
       "movie": False, "plot": False}


def write_config(path: Path, params=None, run=None, extra: str = "") -> Path:
    """test_cli's config writer with this file's smaller defaults."""
    return test_cli.write_config(path, SMALL if params is None else params, RUN if run is None else run, extra)


def error_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("warplane: error:")]


def snapshot_dir(path: Path) -> dict:
    """{name: (bytes, mode)} of every file under path."""
    return {str(p.relative_to(path)): (p.read_bytes(), p.stat().st_mode)
            for p in sorted(path.rglob("*")) if p.is_file()}


def _cli(args, cwd, env=None, **kw):
    full = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "warplane.cli", *map(str, args)], cwd=cwd, env=full,
                          capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A small finished run (no movie, no plot): copy it before changing it."""
    base = tmp_path_factory.mktemp("finished")
    cfg = write_config(base / "c.toml")
    assert cli.main(["run", str(cfg), "--out", str(base / "run"), "-q"]) == 0
    return base / "run"


def copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def fake_ffmpeg(tmp_path: Path, body: str) -> Path:
    """An executable standing in for ffmpeg (IMAGEIO_FFMPEG_EXE): $out is its last argument."""
    exe = tmp_path / "fake-ffmpeg"
    exe.write_text("#!/bin/sh\nfor out; do :; done\n" + body + "\n")
    exe.chmod(0o755)
    return exe


# ------------------------------------------------------------------ 1. a movie that cannot be written
FAILING_FFMPEG = ('cat > /dev/null; printf garbage > "$out"\n'
                  'echo "[out#0/mp4 @ 0x1] Error writing trailer: No space left on device" >&2; exit 1')


def test_movie_command_fails_when_ffmpeg_fails(tmp_path, finished_run):
    run = copy_run(finished_run, tmp_path / "run")
    exe = fake_ffmpeg(tmp_path, FAILING_FFMPEG)
    proc = _cli(["movie", run, "-q"], tmp_path, env={"IMAGEIO_FFMPEG_EXE": str(exe)}, timeout=300)
    assert proc.returncode == cli.EXIT_IO, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and "movie.mp4" in lines[0] and "No space left on device" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and "FFMPEG COMMAND" not in proc.stderr
    assert not (run / "movie.mp4").exists()
    assert not [p.name for p in run.iterdir() if ".part." in p.name]


def test_run_with_failing_movie_exits_nonzero_and_keeps_the_run(tmp_path):
    cfg = write_config(tmp_path / "c.toml", run={**RUN, "movie": True})
    out = tmp_path / "out"
    exe = fake_ffmpeg(tmp_path, FAILING_FFMPEG)
    proc = _cli(["run", cfg, "--out", out, "-q"], tmp_path, env={"IMAGEIO_FFMPEG_EXE": str(exe)}, timeout=300)
    assert proc.returncode == cli.EXIT_IO, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and str(out / "movie.mp4") in lines[0] and "warplane movie" in lines[0], proc.stderr
    assert not (out / "movie.mp4").exists()
    assert read_checkpoint(out / "checkpoint.npz")[0]["step"] == 400  # the run itself is complete


def test_movie_on_a_full_disk(tmp_path, finished_run):
    """A real full disk: a 16 KiB tmpfs (skipped where mounting is not allowed)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if not shutil.which("mount") or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16k", "tmpfs", str(mnt)],
                                                   capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        run = copy_run(finished_run, tmp_path / "run")
        proc = _cli(["movie", run, "--output", mnt / "movie.mp4", "-q"], tmp_path, timeout=300)
        assert proc.returncode == cli.EXIT_IO, proc.stderr
        lines = error_lines(proc.stderr)
        assert len(lines) == 1 and str(mnt / "movie.mp4") in lines[0] and "No space left" in lines[0], proc.stderr
        assert os.listdir(mnt) == []        # neither an unreadable movie.mp4 nor a .part file
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_movie_writer_raises_naming_the_file_when_ffmpeg_fails(tmp_path, monkeypatch):
    from warplane.render import MovieWriter

    exe = fake_ffmpeg(tmp_path, FAILING_FFMPEG)
    import imageio_ffmpeg

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: str(exe))
    target = tmp_path / "m.mp4"
    target.write_bytes(b"old movie")
    with pytest.raises(OSError, match="m.mp4") as info:
        with MovieWriter(target, fps=10) as movie:
            for i in range(3):
                movie.append_frame(np.full((32, 32, 3), 40 * i, np.uint8))
    assert info.value.errno == errno.ENOSPC
    assert target.read_bytes() == b"old movie"          # the old file is left as it was
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fake-ffmpeg", "m.mp4"]


# ------------------------------------------------------------------ 2. a failed resume changes nothing
class _Crash(BaseException):
    """Stands for the process being killed."""


def crashed_run(tmp_path, monkeypatch, capsys) -> Path:
    """Killed after the checkpoint at 200 with frames and rows up to 300 on disk."""
    cfg = write_config(tmp_path / "c.toml")
    out = tmp_path / "crashed"
    original = Engine._advance      # the run loop advances to each event with one call

    def crash_after_300(self, steps):
        if self.step >= 300:
            raise _Crash()
        return original(self, steps)

    monkeypatch.setattr(Engine, "_advance", crash_after_300)
    with pytest.raises(_Crash):
        cli.main(["run", str(cfg), "--out", str(out), "-q"])
    monkeypatch.undo()
    capsys.readouterr()
    assert [s.step for s in read_trajectory(out / "trajectory.gsd")][-1] == 300
    return out


def test_resume_on_a_missing_device_changes_nothing(tmp_path, capsys, monkeypatch):
    out = crashed_run(tmp_path, monkeypatch, capsys)
    (out / ".checkpoint.npz.abcd1234.tmp").write_bytes(b"left by kill -9")
    before = snapshot_dir(out)
    code, err = run_main(["resume", out, "--device", "cuda:7", "--steps", "600", "-q"], capsys)
    assert code == cli.EXIT_USAGE and "cuda:7" in err
    assert snapshot_dir(out) == before            # config.toml, trajectory, thermo, leftovers: untouched
    code, err = run_main(["resume", out, "-q"], capsys)  # a plain resume still works
    assert code == 0, err
    assert read_checkpoint(out / "checkpoint.npz")[0]["step"] == 400
    assert not (out / ".checkpoint.npz.abcd1234.tmp").exists()
    mode = lambda name: stat.S_IMODE((out / name).stat().st_mode)  # noqa: E731
    assert mode("trajectory.gsd") == mode("thermo.csv")              # also after it was cut back


def test_resume_with_inconsistent_files_changes_nothing(tmp_path, capsys, monkeypatch):
    out = crashed_run(tmp_path, monkeypatch, capsys)
    text = (out / "thermo.csv").read_text().splitlines()
    (out / "thermo.csv").write_text("\n".join(text[:3]) + "\n")  # rows missing before the checkpoint
    before = snapshot_dir(out)
    code, err = run_main(["resume", out, "-q"], capsys)
    assert code == cli.EXIT_USAGE and "rows" in err
    assert snapshot_dir(out) == before            # the trajectory was not cut back


def test_overwrite_with_a_bad_device_keeps_the_old_run(tmp_path, capsys, finished_run):
    run = copy_run(finished_run, tmp_path / "run")
    before = snapshot_dir(run)
    cfg = write_config(tmp_path / "c.toml")
    code, err = run_main(["run", cfg, "--out", run, "--overwrite", "--device", "cuda:7", "-q"], capsys)
    assert code == cli.EXIT_USAGE and "cuda:7" in err
    assert snapshot_dir(run) == before


# ------------------------------------------------------------------ 3. leftovers of killed writers
LEFTOVERS = [".checkpoint.npz.abcd1234.tmp", ".movie.mp4.x_y9z8w7.part.mp4", ".thermo.csv.qwertyui.tmp",
             ".config.toml.zzzzzzzz.tmp", ".trajectory.gsd.truncate.tmp"]
USER_FILES = [".checkpoint.npz.tmp", "notes.tmp", ".mydata.abcd1234.tmp", "checkpoint.npz.abcd1234.tmp",
              ".movie.mp4.abcd1234.part.gif"]


def test_resume_and_overwrite_remove_warplanes_leftovers_only(tmp_path, capsys, finished_run):
    for how in ("resume", "overwrite"):
        run = copy_run(finished_run, tmp_path / how)
        for name in LEFTOVERS + USER_FILES:
            (run / name).write_bytes(b"x")
        if how == "resume":
            code, err = run_main(["resume", run, "--steps", "600", "-q"], capsys)
        else:
            code, err = run_main(["run", write_config(tmp_path / "c.toml"), "--out", run, "--overwrite", "-q"],
                                 capsys)
        assert code == 0, err
        names = {p.name for p in run.iterdir()}
        assert not names & set(LEFTOVERS), (how, names)
        assert names >= set(USER_FILES), (how, names)


def _wait_for(path: Path, proc, timeout=120.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists():
            return
        if proc.poll() is not None:
            raise AssertionError(f"ended early: {proc.communicate()}")
        time.sleep(0.05)
    raise AssertionError(f"{path} did not appear")


def test_sigterm_during_the_end_of_run_movie(tmp_path):
    """SIGTERM while the movie is written: exit 130 with a message, no .part file left."""
    marker = tmp_path / "ffmpeg-started"
    exe = fake_ffmpeg(tmp_path, f'printf x > "$out"; touch {marker}; exec sleep 30')
    cfg = write_config(tmp_path / "c.toml", run={**RUN, "movie": True})
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "warplane.cli", "run", str(cfg), "--out", str(out), "-q"],
                            cwd=tmp_path, env={**os.environ, "IMAGEIO_FFMPEG_EXE": str(exe)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(marker, proc)
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err
    assert not [p.name for p in out.iterdir() if ".part." in p.name]
    assert not (out / "movie.mp4").exists()
    assert read_checkpoint(out / "checkpoint.npz")[0]["step"] == 400


# ------------------------------------------------------------------ 4. --steps stands in
def test_steps_flag_stands_in_for_steps_and_t_end(tmp_path, capsys):
    cfg = write_config(tmp_path / "c.toml", run={k: v for k, v in RUN.items() if k != "steps"})
    code, err = run_main(["run", cfg, "--out", tmp_path / "o", "--steps", "200", "-q"], capsys)
    assert code == 0, err
    assert load_config(tmp_path / "o" / "config.toml").run.steps == 200
    code, err = run_main(["run", cfg, "--out", tmp_path / "p", "-q"], capsys)  # without it: still an error
    assert code == cli.EXIT_USAGE and "exactly one of 'steps'" in err


# ------------------------------------------------------------------ 5. limits up front
def test_steps_beyond_any_finish_are_refused_up_front(tmp_path):
    cfg = write_config(tmp_path / "c.toml", run={**RUN, "steps": 9000000000000000000})
    proc = _cli(["run", cfg, "--out", tmp_path / "o", "-q"], tmp_path, timeout=60)
    assert proc.returncode == cli.EXIT_USAGE and "'steps'" in proc.stderr and "1000000000000" in proc.stderr
    assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="run key 't_end'"):
        config_from_dict({"params": SMALL, "run": {"t_end": 1e300}})
    with pytest.raises(ValueError, match="run key 'steps'"):
        config_from_dict({"params": SMALL, "run": {**RUN}}).replace_run(steps=10 ** 13)


def test_box_too_large_for_warp_names_L(tmp_path, capsys):
    from warplane.limits import MAX_ARRAY_BYTES, array_bytes, list_capacity, max_box_side
    from warplane.params import WCA_CUTOFF

    cfg = write_config(tmp_path / "c.toml", params={**SMALL, "L": 100000.0})
    code, err = run_main(["run", cfg, "--out", tmp_path / "o", "-q"], capsys)
    assert code == cli.EXIT_USAGE, err
    assert "parameter 'L'" in err and "L <= 4095" in err and "32-bit" in err
    assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="parameter 'L'"):
        wl.Simulation(wl.Params(L=5000.0, init_steps=0))   # refused before any allocation
    # the bound: the largest L whose (grown) Verlet list fits 2^31 bytes
    L = max_box_side(1.0, WCA_CUTOFF, 0.4)
    assert array_bytes(L, 1.0, WCA_CUTOFF, 0.4) <= MAX_ARRAY_BYTES < array_bytes(L + 1, 1.0, WCA_CUTOFF, 0.4)
    sim = wl.Simulation(wl.Params(L=10.0, init_steps=0))
    assert sim.engine.state.nlist.capacity == list_capacity(WCA_CUTOFF + 0.4, 1.0)


def test_skin_range_is_checked_and_documented(tmp_path, capsys):
    for skin, message in ((5.0, "run key 'skin' must be in (0, 2.245]"), (2.0, "run key 'skin' = 2.0 is too large")):
        cfg = write_config(tmp_path / "c.toml", params={**SMALL, "L": 8.0}, run={**RUN, "skin": skin})
        code, err = run_main(["run", cfg, "--out", tmp_path / "o", "-q"], capsys)
        assert code == cli.EXIT_USAGE and message in err, err
    docs = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    rows = [ln for ln in docs.splitlines() if ln.startswith("| `skin` |")]
    assert rows and all("2 × cut-off" in r and "3 (cut-off + skin)" in r for r in rows), rows


def test_bench_and_movie_refuse_bad_counts(tmp_path, capsys, finished_run):
    code, err = run_main(["bench", "--N", "4"], capsys)
    assert code == cli.EXIT_USAGE and "--N" in err and "'L'" not in err and ">= 36" in err
    assert run_main(["bench", "--N", "100", "--steps", "0"], capsys)[0] == cli.EXIT_USAGE
    run = copy_run(finished_run, tmp_path / "run")
    for flag in ("--stride", "--fps"):
        code, err = run_main(["movie", run, flag, "0", "-q"], capsys)
        assert code == cli.EXIT_USAGE and ">= 1" in err
    assert not (run / "movie.mp4").exists()


# ------------------------------------------------------------------ 6. messages that name the file
def test_config_not_utf8_or_unreadable_names_the_file(tmp_path, capsys, monkeypatch):
    cfg = tmp_path / "latin1.toml"
    cfg.write_bytes("[run]\nname = \"caf\xe9\"\nsteps = 10\n".encode("latin-1"))
    code, err = run_main(["run", cfg, "--out", tmp_path / "o", "-q"], capsys)
    assert code == cli.EXIT_USAGE and str(cfg) in err and "not UTF-8" in err, err

    good = write_config(tmp_path / "good.toml")
    real_open = Path.open

    def failing_open(self, *a, **k):
        if self.name == "good.toml":
            raise OSError(errno.EIO, "Input/output error")
        return real_open(self, *a, **k)

    monkeypatch.setattr(Path, "open", failing_open)
    code, err = run_main(["run", good, "--out", tmp_path / "o", "-q"], capsys)
    monkeypatch.undo()
    assert code == cli.EXIT_IO and str(good) in err and "Input/output error" in err, err


SWEEP_TOML = """[params]
L = 10.0
init_steps = 50
[sweep]
V0 = [1.0]
friction_ratio = [0.2, 1.0]
[run]
steps = 200
thermo_every = 100
"""


def test_corrupt_sweep_point_files_are_reported(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP_TOML)
    out = tmp_path / "sweep"
    assert run_main(["sweep", cfg, "--out", out, "-q"], capsys)[0] == 0
    bad = sorted((out / "points").glob("*.json"))[0]
    bad.write_text('{"format": "warplane-sweep-po')           # cut short (a disk error, an editor ...)
    code, err = run_main(["phase-diagram", out, "-q"], capsys)
    assert code == 0 and f"warplane: warning: the point file {bad}" in err and "left out" in err, err
    code, err = run_main(["sweep", cfg, "--out", out, "-q"], capsys)
    assert code == 0 and f"warplane: warning: the point file {bad}" in err and "computed again" in err, err
    assert json_ok(bad)


def test_sweep_restart_removes_leftovers_of_its_writers(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP_TOML)
    out = tmp_path / "sweep"
    assert run_main(["sweep", cfg, "--out", out, "-q"], capsys)[0] == 0
    ours = [out / ".sweep.toml.abcd1234.tmp", out / "points" / ".V0=1.0_ar=0.2.json.abcd1234.tmp",
            out / "checkpoints" / ".V0=1.0_ar=0.2+1.npz.x1y2z3w4.tmp", out / ".phase_diagram.png.abcdefgh.tmp"]
    theirs = [out / "notes.txt", out / "points" / "mine.tmp", out / ".hidden.abcd1234.tmp"]
    for p in ours + theirs:
        p.parent.mkdir(exist_ok=True)
        p.write_bytes(b"x")
    assert run_main(["sweep", cfg, "--out", out, "-q"], capsys)[0] == 0
    assert [p.exists() for p in ours] == [False] * len(ours)
    assert all(p.exists() for p in theirs)


def json_ok(path: Path) -> bool:
    import json

    return json.loads(path.read_text())["format"] == "warplane-sweep-point-1"


def test_corrupt_sweep_checkpoint_is_a_warplane_warning(tmp_path, capsys):
    from warplane.sweep import SweepConfig

    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP_TOML)
    out = tmp_path / "sweep"
    config = SweepConfig.load(cfg)
    first = config.points()[0].key
    (out / "checkpoints").mkdir(parents=True)
    (out / "sweep.toml").write_text(config.to_toml())      # a sweep killed in its first point
    (out / "checkpoints" / f"{first}+1.npz").write_bytes(b"PK\x03\x04 cut short by a crash")
    code, err = run_main(["sweep", cfg, "--out", out, "-q"], capsys)
    assert code == 0, err
    assert "warplane: warning: ignoring the unreadable batch checkpoint" in err and "starts again" in err, err
    assert "RuntimeWarning" not in err and "warnings.warn" not in err


# ------------------------------------------------------------------ 7. small things
def test_trajectory_has_the_permissions_of_the_other_files(finished_run):
    mode = lambda name: stat.S_IMODE((finished_run / name).stat().st_mode)  # noqa: E731
    assert mode("trajectory.gsd") == mode("thermo.csv") == mode("config.toml")


def test_every_option_has_help_text():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    missing = [f"{name} {opt.option_strings}" for name, p in sub.choices.items() for opt in p._actions
               if opt.option_strings and opt.dest != "help" and not opt.help]
    assert not missing, missing


def test_profiles_of_one_snapshot():
    from warplane.analysis import profiles

    sim = wl.Simulation(wl.Params(L=10.0, init_steps=50))
    snap = sim.snapshot()
    one = profiles(snap)
    assert one.n_frames == 1 and np.allclose(one.density, profiles([snap]).density)
    with pytest.raises(ValueError, match="Snapshot or an iterable"):
        profiles(3.0)


def test_short_informative_reprs():
    from warplane.analysis import Profiles, Recorder

    sim = wl.Simulation(wl.Params(L=10.0, init_steps=50))
    rec = Recorder(sim, every=10)
    sim.run(20)
    for obj, words in ((sim, ("Simulation", "N=100", "L=10", "step=20", "cpu")),
                       (Profiles(10.0), ("Profiles", "L=10", "n_strips=10", "frames=0")),
                       (rec, ("Recorder", "every=10", "rows=3"))):
        text = repr(obj)
        assert " at 0x" not in text and len(text) < 200 and all(w in text for w in words), text


def test_ctrl_c_during_the_initial_protocol_stops_promptly(tmp_path):
    cfg = write_config(tmp_path / "c.toml", params={**SMALL, "init_steps": 50_000_000})
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "warplane.cli", "run", str(cfg), "--out", str(out)],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        assert "initial protocol" in line, line
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        t0 = time.time()
        rest = proc.communicate(timeout=60)[1]
        waited = time.time() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == cli.EXIT_INTERRUPTED, rest
    assert waited < 20
    assert "interrupted by SIGINT during the initial protocol" in rest and "no checkpoint" in rest, rest
    assert not out.exists()
