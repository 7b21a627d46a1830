"""Files changed by hand or by a fault between two commands: point files that hold another point,
lack fields or nest too deeply, impossible checkpoint contents, unreadable series files and rewrites
that must keep a file's mode.  Each is refused or set aside with a message naming the file, never a
traceback."""

import csv
import json
import os
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest

from warplane import cli
from warplane.io import read_checkpoint, save_checkpoint

from test_failure_paths import snapshot_dir, write_config

SWEEP_TOML = """[params]
L = 10.0
init_steps = 50
[sweep]
V0 = [1.0]
friction_ratio = [0.2, 1.0]
[run]
steps = {steps}
thermo_every = 100
"""
KEY_A = "V0=1.0_ar=0.2_ax=1.0_L=10.0_seed=0"
KEY_B = "V0=1.0_ar=1.0_ax=1.0_L=10.0_seed=0"
SCALARS = ("order_parameter", "order_parameter_std", "order_parameter_y", "drift_velocity", "phase")
DEEP = "[" * 200000


def run_main(args, capsys):
    code = cli.main([str(a) for a in args])
    _, err = capsys.readouterr()
    assert "Traceback" not in err and "Error:" not in err, err
    return code, err


def warnings_naming(err: str, path: Path) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith(f"warplane: warning: the point file {path}")]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """A finished sweep of two points (copy it before changing it)."""
    base = tmp_path_factory.mktemp("sweep")
    cfg = base / "s.toml"
    cfg.write_text(SWEEP_TOML.format(steps=200))
    assert cli.main(["sweep", str(cfg), "--out", str(base / "sweep"), "-q"]) == 0
    return base / "sweep"


def copy_sweep(src: Path, tmp_path: Path) -> tuple[Path, Path]:
    out = tmp_path / "sweep"
    shutil.copytree(src, out)
    return out, out / "sweep.toml"


def csv_rows(out: Path) -> list[dict]:
    with open(out / "phase_diagram.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def point(out: Path, key: str) -> dict:
    return json.loads((out / "points" / f"{key}.json").read_text())


# ------------------------------------------------------------------ a point file holding another point
def test_a_point_file_edited_to_another_point_is_left_out_and_recomputed(tmp_path, capsys, sweep_dir):
    out, cfg = copy_sweep(sweep_dir, tmp_path)
    original = point(out, KEY_A)
    bad = out / "points" / f"{KEY_A}.json"
    edited = dict(original, V0=3.0, key=KEY_A.replace("V0=1.0", "V0=3.0"))
    edited["params"] = dict(original["params"], V0=3.0)
    bad.write_text(json.dumps(edited))
    code, err = run_main(["phase-diagram", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, bad)) == 1 and "left out" in err, err
    assert [r["V0"] for r in csv_rows(out)] == ["1.0"]                 # no row of V0 = 3.0
    code, err = run_main(["sweep", cfg, "--out", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, bad)) == 1 and "computed again" in err, err
    assert {k: point(out, KEY_A)[k] for k in SCALARS} == {k: original[k] for k in SCALARS}


def test_a_point_file_copied_over_another_is_left_out_and_recomputed(tmp_path, capsys, sweep_dir):
    out, cfg = copy_sweep(sweep_dir, tmp_path)
    original = point(out, KEY_A)
    bad = out / "points" / f"{KEY_A}.json"
    shutil.copy(out / "points" / f"{KEY_B}.json", bad)
    code, err = run_main(["phase-diagram", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, bad)) == 1, err
    assert [r["friction_ratio"] for r in csv_rows(out)] == ["1.0"]     # not a doubled point
    code, err = run_main(["sweep", cfg, "--out", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, bad)) == 1 and "computed again" in err, err
    assert {k: point(out, KEY_A)[k] for k in SCALARS} == {k: original[k] for k in SCALARS}
    code, err = run_main(["phase-diagram", out, "-q"], capsys)
    assert code == 0 and "warning" not in err and len(csv_rows(out)) == 2, err


def test_a_point_file_of_other_run_settings_is_recomputed(tmp_path, capsys, sweep_dir):
    """A file of the same point but another [run] steps (and t_end): not a result of this sweep."""
    cfg = tmp_path / "long.toml"
    cfg.write_text(SWEEP_TOML.format(steps=300))
    out = tmp_path / "long"
    assert run_main(["sweep", cfg, "--out", out, "-q"], capsys)[0] == 0
    for suffix in (".json", ".npz"):
        shutil.copy(sweep_dir / "points" / (KEY_A + suffix), out / "points" / (KEY_A + suffix))
    bad = out / "points" / f"{KEY_A}.json"
    code, err = run_main(["phase-diagram", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, bad)) == 1 and "steps" in err, err
    code, err = run_main(["sweep", cfg, "--out", out, "-q"], capsys)
    assert code == 0 and "computed again" in err, err
    assert point(out, KEY_A)["steps"] == 300


def test_a_point_file_not_of_the_sweep_is_left_out(tmp_path, capsys, sweep_dir):
    out, _ = copy_sweep(sweep_dir, tmp_path)
    stray = out / "points" / f"{KEY_A.replace('V0=1.0', 'V0=3.0')}.json"
    edited = point(out, KEY_A)
    edited.update(V0=3.0, key=stray.stem, params=dict(edited["params"], V0=3.0))
    stray.write_text(json.dumps(edited))
    code, err = run_main(["phase-diagram", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, stray)) == 1 and "not a point of the sweep" in err, err
    assert [r["V0"] for r in csv_rows(out)] == ["1.0", "1.0"]                 # no row of V0 = 3.0


# ------------------------------------------------------------------ missing or mistyped fields, deep nesting
@pytest.mark.parametrize("content", [
    '{"format": "warplane-sweep-point-1"}',
    "order_parameter=abc",
    "params=7",
    DEEP,
], ids=["format-only", "mistyped", "params-not-a-table", "nested"])
def test_an_unusable_point_file_is_reported_by_every_reader_and_recomputed(tmp_path, capsys, sweep_dir, content):
    out, cfg = copy_sweep(sweep_dir, tmp_path)
    bad = out / "points" / f"{KEY_A}.json"
    if "=" in content and not content.startswith("{"):
        key, value = content.split("=")
        data = point(out, KEY_A)
        data[key] = value if not value.isdigit() else int(value)
        content = json.dumps(data)
    bad.write_text(content)
    for args in (["phase-diagram", out, "-q"], ["phase-diagram", out, "--relabel", "-q"]):
        code, err = run_main(args, capsys)
        assert code == 0 and len(warnings_naming(err, bad)) == 1, (args, err)
        assert len(csv_rows(out)) == 1
    code, err = run_main(["sweep", cfg, "--out", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, bad)) == 1 and "computed again" in err, err
    assert point(out, KEY_A)["format"] == "warplane-sweep-point-1"
    assert run_main(["phase-diagram", out, "-q"], capsys) == (0, "")


def test_phase_diagram_warns_once_per_unusable_point_file(tmp_path, capsys, sweep_dir):
    out, _ = copy_sweep(sweep_dir, tmp_path)
    bad = out / "points" / f"{KEY_A}.json"
    bad.write_text('{"format": "warplane-sweep-po')          # cut short
    code, err = run_main(["phase-diagram", out, "-q"], capsys)
    assert code == 0 and len(warnings_naming(err, bad)) == 1, err


def test_a_deeply_nested_configuration_names_the_file(tmp_path, capsys):
    cfg = tmp_path / "deep.toml"
    cfg.write_text("[params]\nL = " + DEEP + "\n")
    for args in (["run", cfg, "--out", tmp_path / "o", "-q"], ["sweep", cfg, "--out", tmp_path / "s", "-q"]):
        code, err = run_main(args, capsys)
        assert code == cli.EXIT_USAGE and f"warplane: error: configuration file {str(cfg)!r}" in err, err


# ------------------------------------------------------------------ unreadable series files
@pytest.mark.parametrize("content", [os.urandom(256), b"PK\x03\x04 cut short"], ids=["random", "cut"])
def test_relabel_names_an_unreadable_series_file_and_suggests_no_unsafe_load(tmp_path, capsys, sweep_dir, content):
    out, _ = copy_sweep(sweep_dir, tmp_path)
    series = out / "points" / f"{KEY_A}.npz"
    series.write_bytes(content)
    code, err = run_main(["phase-diagram", out, "--relabel", "-q"], capsys)
    assert code == cli.EXIT_USAGE and str(series) in err and "unreadable" in err, err
    assert "allow_pickle" not in err and "unsafe" not in err


def test_relabel_names_a_series_file_without_its_columns(tmp_path, capsys, sweep_dir):
    out, _ = copy_sweep(sweep_dir, tmp_path)
    series = out / "points" / f"{KEY_A}.npz"
    np.savez(series, step=np.arange(3))
    code, err = run_main(["phase-diagram", out, "--relabel", "-q"], capsys)
    assert code == cli.EXIT_USAGE and str(series) in err and "'time'" in err, err


# ------------------------------------------------------------------ impossible checkpoint contents
SMALL = {"L": 10.0, "V0": 4.0, "friction_ratio": 1.0, "init_steps": 100}
RUN = {"steps": 400, "trajectory_every": 100, "thermo_every": 50, "checkpoint_every": 200,
       "movie": False, "plot": False}


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("finished")
    cfg = write_config(base / "c.toml", SMALL, RUN)
    assert cli.main(["run", str(cfg), "--out", str(base / "run"), "-q"]) == 0
    return base / "run"


def tamper_checkpoint(path: Path, state=None, arrays=None, meta_text=None) -> None:
    """Rewrite a checkpoint with some state entries or arrays changed (or its meta text replaced)."""
    with np.load(path) as z:
        entries = {k: z[k] for k in z.files}
    meta = json.loads(str(entries["meta"][()]))
    meta["state"].update(state or {})
    entries["meta"] = np.array(meta_text if meta_text is not None else json.dumps(meta))
    entries.update(arrays or {})
    np.savez(path, **entries)


def _x(ck: Path, change):
    x = read_checkpoint(ck)[0]["x"].copy()
    return change(x)


IMPOSSIBLE = [
    ("step", dict(state={"step": -5})),
    ("step", dict(state={"step": 2.5})),
    ("x", dict(arrays={"x": lambda ck: _x(ck, lambda x: (x.__setitem__((0, 0), 1e6), x)[1])})),
    ("x", dict(arrays={"x": lambda ck: _x(ck, lambda x: (x.__setitem__((3, 1), np.nan), x)[1])})),
    ("x", dict(arrays={"x": lambda ck: _x(ck, lambda x: x.astype(np.float32))})),
    ("vh", dict(arrays={"vh": lambda ck: read_checkpoint(ck)[0]["vh"][:-1]})),
    ("params", dict(state={"params": [{"L": "ten"}]})),
    ("meta", dict(meta_text=DEEP)),
]


@pytest.mark.parametrize("field,change", IMPOSSIBLE,
                         ids=["negative-step", "float-step", "far-outside", "nan", "float32", "short", "params",
                              "nested-meta"])
def test_impossible_checkpoint_contents_are_refused_naming_file_and_field(tmp_path, capsys, finished_run, field,
                                                                          change):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    ck = run / "checkpoint.npz"
    arrays = {k: f(ck) for k, f in change.get("arrays", {}).items()}
    tamper_checkpoint(ck, change.get("state"), arrays, change.get("meta_text"))
    with pytest.raises(ValueError) as info:
        read_checkpoint(ck)
    assert str(ck) in str(info.value) and repr(field) in str(info.value), info.value
    before = snapshot_dir(run)
    code, err = run_main(["resume", run, "--steps", "600", "-q"], capsys)
    assert code == cli.EXIT_USAGE and str(ck) in err and repr(field) in err, err
    assert snapshot_dir(run) == before


def test_a_checkpoint_this_program_writes_reads_back(tmp_path):
    """The checks refuse nothing real: positions in the box, float32 runs, ensembles."""
    import warplane as wl

    for sim in (wl.Simulation(wl.Params(L=10.0, init_steps=20), precision="float32"),
                wl.Ensemble([wl.Params(L=10.0, init_steps=20), wl.Params(L=10.0, V0=2.0, init_steps=20)], seeds=[0, 1])):
        sim.run(50)
        path = save_checkpoint(sim, tmp_path / "c.npz")
        state, _ = read_checkpoint(path)
        assert state["step"] == 50 and state["x"].dtype == np.dtype(sim.precision)


# ------------------------------------------------------------------ rewrites keep a file's mode
@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def private(directory: Path) -> dict:
    """Make every file under ``directory`` 0600 (as made under umask 077); returns {path: mode}."""
    for p in directory.rglob("*"):
        if p.is_file():
            p.chmod(0o600)
    return modes(directory)


def modes(directory: Path) -> dict:
    return {str(p.relative_to(directory)): stat.S_IMODE(p.stat().st_mode) for p in directory.rglob("*") if p.is_file()}


def test_rewritten_run_files_keep_their_mode(tmp_path, capsys, finished_run, umask_022):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    for args in (["analyze", run, "-q"], ["resume", run, "--steps", "600", "-q"], ["movie", run, "-q"],
                 ["analyze", run, "-q"], ["movie", run, "-q"]):
        before = private(run)
        code, err = run_main(args, capsys)
        assert code == 0, (args, err)
        after = modes(run)
        assert {k: after[k] for k in before} == before, args
    assert {"checkpoint.npz", "config.toml", "thermo.csv", "trajectory.gsd", "movie.mp4",
            "analysis/summary.json"} <= set(after)
    (run / "movie.mp4").unlink()
    assert run_main(["movie", run, "-q"], capsys)[0] == 0
    assert stat.S_IMODE((run / "movie.mp4").stat().st_mode) == 0o644        # a new file: the umask's


def test_rewritten_sweep_files_keep_their_mode(tmp_path, capsys, sweep_dir, umask_022):
    out, cfg = copy_sweep(sweep_dir, tmp_path)
    assert run_main(["phase-diagram", out, "-q"], capsys)[0] == 0
    (out / "points" / f"{KEY_A}.json").write_text("{}")          # computed again: its files are rewritten
    for args in (["phase-diagram", out, "-q"], ["sweep", cfg, "--out", out, "-q"]):
        before = private(out)
        code, err = run_main(args, capsys)
        assert code == 0, (args, err)
        after = modes(out)
        assert {k: after[k] for k in before} == before, args
    assert {"phase_diagram.csv", "phase_diagram.png", f"points/{KEY_A}.json", f"points/{KEY_A}.npz"} <= set(after)


# ------------------------------------------------------------------ progress written to a file
def progress_lines(err: str, desc: str) -> list[str]:
    return [ln for ln in err.replace("\r", "\n").splitlines() if ln.startswith(desc) and "%" in ln]


def test_progress_into_a_file_is_a_line_every_few_percent(tmp_path, capsys):
    """Where stderr is no terminal (here captured), a run and a sweep write plain lines, not a bar
    redrawn per refresh."""
    cfg = write_config(tmp_path / "c.toml", SMALL, dict(RUN, steps=4000, trajectory_every=1000,
                                                         checkpoint_every=4000, name="prog"))
    code, err = run_main(["run", cfg, "--out", tmp_path / "run"], capsys)
    assert code == 0, err
    lines = progress_lines(err, "prog")
    assert "\r" not in err and 1 <= len(lines) <= 21, err
    assert lines[-1].startswith("prog: 100% (4000/4000 step)"), lines
    sweep_cfg = tmp_path / "s.toml"
    sweep_cfg.write_text(SWEEP_TOML.format(steps=2000))
    code, err = run_main(["sweep", sweep_cfg, "--out", tmp_path / "sweep"], capsys)
    assert code == 0, err
    lines = progress_lines(err, "s (2 of 2 points)")
    assert "\r" not in err and 1 <= len(lines) <= 21, err
    assert lines[-1].startswith("s (2 of 2 points): 100% (4000/4000 step)"), lines
