"""Parameter sweeps: one result file per state point, exact resume, the Ensemble batch path,
configuration errors and the phase-diagram command."""

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import warplane as wl

from warplane import cli, sweep
from warplane.analysis import classify_phase, flow_stop_time
from warplane.sweep import SweepConfig, load_results, load_series, run_points, run_sweep

BASE = {"L": 10.0, "init_steps": 200}
SWEEP = {"V0": [1.0, 4.0], "friction_ratio": [0.2, 1.0], "seeds": [0, 1]}        # 8 points, N = 100
RUN = {"steps": 1000, "thermo_every": 100}
SCALARS = ("order_parameter", "order_parameter_std", "order_parameter_y", "drift_velocity", "drift_velocity_std",
           "phase")


def toml_text(params=BASE, sweep=SWEEP, run=RUN) -> str:
    from warplane.config import _toml_value

    lines = []
    for name, table in (("params", params), ("sweep", sweep), ("run", run)):
        lines.append(f"[{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def config(**changes) -> SweepConfig:
    data = {"params": dict(BASE), "sweep": dict(SWEEP), "run": dict(RUN)}
    for table, values in changes.items():
        data[table].update(values)
    return SweepConfig.from_dict(data, name="t")


def run_main(args, capsys):
    code = cli.main([str(a) for a in args])
    _, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, err


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """An uninterrupted sweep of the 8 points (the reference)."""
    out = tmp_path_factory.mktemp("straight")
    summary = run_sweep(config(), out, progress=False)
    assert len(summary["computed"]) == 8 and not summary["interrupted"]
    return out


def test_one_file_per_point_with_its_averages_and_series(straight):
    cfg = config()
    keys = [pt.key for pt in cfg.points()]
    assert len(set(keys)) == 8
    assert sorted(p.name for p in (straight / "points").iterdir()) == sorted(
        [f"{k}.json" for k in keys] + [f"{k}.npz" for k in keys])
    results = load_results(straight)
    assert [r["key"] for r in results] == keys
    for pt, r in zip(cfg.points(), results):
        assert (r["V0"], r["friction_ratio"], r["seed"]) == (pt.params.V0, pt.params.friction_ratio, pt.seed)
        assert r["params"] == pt.params.to_dict()
        s = load_series(straight, r["key"])
        assert list(s["step"]) == list(range(0, 1001, 100))
        # averages over t >= average_from (default: half the run), recomputed directly from the series
        w = s["time"] >= 0.5
        assert r["samples_averaged"] == 6 == w.sum()
        assert r["order_parameter"] == pytest.approx(s["order_parameter"][w].mean(), rel=1e-15)
        assert r["order_parameter_y"] == pytest.approx(s["order_parameter_y"][w].mean(), rel=1e-15)
        assert r["drift_velocity"] == pytest.approx(s["drift_velocity"][w].mean(), rel=1e-14, abs=1e-15)
        assert r["drift_velocity_std"] == pytest.approx(s["drift_velocity"][w].std(), rel=1e-12, abs=1e-15)
        assert r["phase"] == classify_phase(s, pt.params, t_min=0.5)
        stop = flow_stop_time(s["time"], s["drift_velocity"], pt.params.V0)
        assert r["flow_stopped_at"] == (None if np.isnan(stop) else stop)
    arr = load_results(straight, as_array=True)
    assert arr.shape == (8,) and np.array_equal(arr["order_parameter"], [r["order_parameter"] for r in results])


def test_interrupted_sweep_resumes_skipping_finished_points_and_matches_bitwise(tmp_path, straight, monkeypatch):
    out = tmp_path / "s"
    calls = []

    def stop_after_two(result):
        calls.append(result["key"])
        if len(calls) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(config(), out, progress=False, on_point=stop_after_two)
    first = sorted((out / "points").glob("*.json"))
    assert len(first) == 2
    mtimes = {p.name: p.stat().st_mtime_ns for p in first}

    computed = []
    real = sweep.point_result
    monkeypatch.setattr(sweep.runner, "point_result", lambda pt, *a: computed.append(pt.key) or real(pt, *a))
    summary = run_sweep(config(), out, progress=False)
    assert sorted(summary["skipped"]) == sorted(calls)
    assert len(computed) == 6 and not set(computed) & set(calls)
    assert {p.name: p.stat().st_mtime_ns for p in first} == mtimes
    a, b = load_results(straight), load_results(out)
    assert [r["key"] for r in a] == [r["key"] for r in b]
    for ra, rb in zip(a, b):
        for k in SCALARS:
            assert ra[k] == rb[k], (ra["key"], k)          # bit for bit (CPU, float64)
        sa, sb = load_series(straight, ra["key"]), load_series(out, rb["key"])
        assert all(np.array_equal(sa[k], sb[k]) for k in sa)
    # a finished sweep run again computes nothing
    assert run_sweep(config(), out, progress=False)["computed"] == []


def test_ensemble_batches_equal_points_run_one_by_one(straight):
    cfg = config()
    pts = cfg.points()[::2] + cfg.points()[1::2]      # mixed order: batches are not in sweep order
    batched = run_points(pts, "cpu", 1000, 100, 0.5, replicas_per_batch=3)
    assert [r["replicas_in_batch"] for r in batched] == [3, 3, 3, 3, 3, 3, 2, 2]
    assert {r["unsafe_blocks"] for r in batched} == {0}  # stored; the CPU tests the list every step
    alone = {r["key"]: r for r in load_results(straight)}
    for r in batched:
        ref = alone[r["key"]]
        assert r["order_parameter"] == ref["order_parameter"] and r["order_parameter_y"] == ref["order_parameter_y"]
        assert r["order_parameter_std"] == ref["order_parameter_std"]
        assert r["drift_velocity"] == pytest.approx(ref["drift_velocity"], rel=1e-12, abs=1e-14)
        assert r["phase"] == ref["phase"]


def test_an_error_in_the_frames_analysis_thread_is_raised_not_lost(monkeypatch):
    """The frames' accumulations run in a worker thread (runner._run_batch); an error there stops the
    batch with that error (here from the 2nd frame on), as it did in the run loop."""
    from warplane.analysis import VelocityCorrelation

    real, calls = VelocityCorrelation.accumulate, []

    def accumulate(self, snap):
        calls.append(snap.step)
        if len(calls) > 1:
            raise RuntimeError("frame analysis failed")
        return real(self, snap)

    monkeypatch.setattr(VelocityCorrelation, "accumulate", accumulate)
    with pytest.raises(RuntimeError, match="frame analysis failed"):
        run_points(config().points()[:1], "cpu", 1000, 100, 0.5, correlation_every=200)
    assert calls[:2] == [600, 800]


def test_velocity_correlation_per_point_enters_the_classification():
    """With correlation_every, each point's C_yy (eq. correlation) over the averaging window is stored
    and its first zero along x is what tells turbulence-like from gas-like disordered flow."""
    from warplane.analysis import VelocityCorrelation

    pts = config().points()[:3]
    res = run_points(pts, "cpu", 1000, 100, 0.5, replicas_per_batch=3, correlation_every=200)
    for pt, r in zip(pts, res):
        assert r["cyy_frames"] == 3  # t = 0.6, 0.8, 1.0
        assert r["cyy_cell"] == pytest.approx(10.0 / 5)
        # the same frames, one by one: the stored first zero and the classification agree
        sim = wl.Simulation(pt.params, seed=pt.seed)
        corr = VelocityCorrelation(cell_size=2.0)
        for _ in range(5):
            sim.run(200)
            if sim.time >= 0.5:
                corr.accumulate(sim.snapshot())
        xc = corr.first_zero_x
        assert (r["cyy_first_zero_x"] is None and np.isnan(xc)) or r["cyy_first_zero_x"] == pytest.approx(xc)
    plain = run_points(pts, "cpu", 1000, 100, 0.5, replicas_per_batch=3)
    assert "cyy_frames" not in plain[0]


def test_species_demixing_per_point_in_an_ensemble_batch():
    """With demixing_every, each replica of an Ensemble batch stores the psi of its own frames: the
    same as SpeciesDemixing over that point's Simulation run alone (a replica follows it)."""
    from warplane.analysis import SpeciesDemixing, demixing_phase
    from warplane.sweep import BatchSettings

    pts = config().points()[:3]
    res = run_points(pts, BatchSettings("cpu", 1000, 100, 0.5, replicas_per_batch=3, demixing_every=200))
    for pt, r in zip(pts, res):
        sim = wl.Simulation(pt.params, seed=pt.seed)
        dmx = SpeciesDemixing()
        for _ in range(5):
            sim.run(200)
            if sim.time >= 0.5:
                dmx.accumulate(sim.snapshot())
        assert r["replicas_in_batch"] == 3 and r["species_demixing_frames"] == 3 == dmx.n_frames
        assert r["species_demixing"] == dmx.demixing
        # the label split by psi (analysis.demixing_phase), stored beside the unchanged label
        assert r["phase_demixing"] == demixing_phase(r["phase"], r["order_parameter"], r["order_parameter_std"],
                                                     r["species_demixing"])
    plain = run_points(pts[:1], BatchSettings("cpu", 200, 100, 0.1))[0]
    assert "species_demixing" not in plain and "phase_demixing" not in plain


def test_point_phase_prefers_the_stored_label_and_recomputes_it_from_older_point_files():
    """sweep.point_phase: a point file's own phase_demixing wins (point_result split the label with the
    Phi of the label's window, which may differ from the stored window mean); without it the label
    is split by the stored psi; without psi it is the stored phase."""
    from warplane.sweep import point_phase

    gas = {"phase": "turbulence", "order_parameter": 0.10, "order_parameter_std": 0.01, "species_demixing": 0.065}
    assert point_phase(gas) == "gas"                                          # recomputed from psi
    assert point_phase({**gas, "phase_demixing": "turbulence"}) == "turbulence"  # the stored label wins
    assert point_phase({**gas, "species_demixing": 0.2}) == "turbulence"      # psi above GAS_DEMIXING_MAX
    older = {k: v for k, v in gas.items() if k != "species_demixing"}
    assert point_phase(older) == "turbulence"                                 # no psi: the label as stored
    assert point_phase({**gas, "phase": "lane", "order_parameter": 0.8}) == "lane"  # only disordered flow splits
    # no std of Phi stored: its fluctuation cannot be checked, so the label stays
    assert point_phase({k: v for k, v in gas.items() if k != "order_parameter_std"}) == "turbulence"


def _same_results(a, b):
    assert [r["key"] for r in a] == [r["key"] for r in b]
    for ra, rb in zip(a, b):
        for k in SCALARS + ("cyy_first_zero_x", "cyy_first_zero_y", "cyy_frames", "samples_averaged", "steps",
                            "work_rate", "excess_rate_y", "transverse_coherence", "transverse_coherence_frames",
                            "species_demixing", "species_demixing_error", "species_demixing_frames"):
            assert ra.get(k) == rb.get(k), (ra["key"], k)   # bit for bit (CPU, float64)


class Progress:
    def __init__(self):
        self.updates = []

    def update(self, n):
        self.updates.append(n)


def test_stopped_ensemble_batch_is_checkpointed_and_continues_bitwise(tmp_path):
    """A batch stopped mid-run is saved (state, series, C_yy sums) and the next call continues it:
    the results and series equal an uninterrupted batch bit for bit, and the checkpoint is removed."""
    pts = config().points()[:3]
    kw = dict(replicas_per_batch=3, correlation_every=200)
    series_ref, series_got = {}, {}
    ref = run_points(pts, "cpu", 1000, 100, 0.5, on_done=lambda r, s: series_ref.update({r["key"]: s}), **kw)
    polls = []

    def stop_at_700():          # polled before each block of 100 steps: stops at step 700, after 2 C_yy frames
        polls.append(1)
        return len(polls) > 7

    ck = tmp_path / "ck"
    assert run_points(pts, "cpu", 1000, 100, 0.5, should_stop=stop_at_700, checkpoint_dir=ck, **kw) == []
    files = list(ck.glob("*.npz"))
    assert [f.name for f in files] == [f"{pts[0].key}+3.npz"]
    from warplane.io import read_checkpoint

    state, extra = read_checkpoint(files[0])
    assert state["step"] == 700 and extra["arrays"]["series__step"].ravel().tolist() == list(range(0, 701, 100))
    assert int(extra["arrays"]["corr0__n_frames"]) == 1      # t = 0.6
    bar = Progress()
    got = run_points(pts, "cpu", 1000, 100, 0.5, checkpoint_dir=ck, progress=bar,
                     on_done=lambda r, s: series_got.update({r["key"]: s}), **kw)
    assert bar.updates == [3 * 700, 300, 300, 300]       # continued from step 700, not started again
    _same_results(ref, got)
    for key, s in series_ref.items():
        assert all(np.array_equal(s[k], series_got[key][k]) for k in s), key
    assert not list(ck.glob("*.npz"))


def test_periodic_checkpoint_survives_a_hard_stop(tmp_path):
    """checkpoint_every: a run killed without warning continues from its last periodic checkpoint."""
    pts = config().points()[:1]

    class Killed(Exception):
        pass

    class Bar:                 # dies after 500 steps, as a killed process would, with no chance to save
        n = 0

        def update(self, k):
            self.n += k
            if self.n >= 500:
                raise Killed

    ref = run_points(pts, "cpu", 1000, 100, 0.5, correlation_every=200)
    ck = tmp_path / "ck"
    with pytest.raises(Killed):
        run_points(pts, "cpu", 1000, 100, 0.5, correlation_every=200, progress=Bar(), checkpoint_dir=ck,
                   checkpoint_every=300)
    from warplane.io import read_checkpoint

    assert read_checkpoint(next(ck.glob("*.npz")))[0]["step"] == 300
    bar = Progress()
    _same_results(ref, run_points(pts, "cpu", 1000, 100, 0.5, correlation_every=200, checkpoint_dir=ck, progress=bar))
    assert bar.updates[0] == 300


def test_batch_checkpoint_of_other_settings_is_ignored_with_a_warning(tmp_path):
    pts = config().points()[:1]
    ck = tmp_path / "ck"
    polls = []
    run_points(pts, "cpu", 1000, 100, 0.5, checkpoint_dir=ck, should_stop=lambda: polls.append(1) or len(polls) > 3)
    assert len(list(ck.glob("*.npz"))) == 1
    bar = Progress()
    with pytest.warns(RuntimeWarning, match="written for other settings"):
        got = run_points(pts, "cpu", 1000, 100, 0.3, checkpoint_dir=ck, progress=bar)
    assert bar.updates == [100] * 10                      # started again from step 0
    _same_results(run_points(pts, "cpu", 1000, 100, 0.3), got)


def test_sweep_interrupted_mid_point_keeps_its_progress(tmp_path, straight, monkeypatch):
    """run_sweep: a stop inside a point leaves DIR/checkpoints/<key>+1.npz; the resumed sweep ends
    with the uninterrupted sweep's results and no checkpoint left."""
    out = tmp_path / "s"
    polls = []
    summary = run_sweep(config(), out, progress=False, should_stop=lambda: polls.append(1) or len(polls) > 15)
    assert summary["interrupted"] and len(summary["computed"]) == 1
    assert [f.name for f in (out / "checkpoints").glob("*.npz")] == [f"{config().points()[1].key}+1.npz"]
    resumed = []
    real = sweep._resume_batch
    monkeypatch.setattr(sweep.runner, "_resume_batch",
                        lambda *a: resumed.append(None if (r := real(*a)) is None else r[0].step) or r)
    again = run_sweep(config(), out, progress=False)
    assert len(again["computed"]) == 7
    assert resumed == [500] + [None] * 6                  # the stopped point continued from step 500
    _same_results(load_results(straight), load_results(out))
    assert not list((out / "checkpoints").glob("*.npz"))


def test_batches_group_points_by_box_size():
    cfg = config(sweep={"L": [10.0, 12.0], "seeds": [0]})
    batches = sweep._batches(cfg.points(), 3)
    assert [len(b) for b in batches] == [3, 1, 3, 1]
    assert all(len({pt.params.L for pt in b}) == 1 for b in batches)


def test_changed_config_is_refused_and_execution_keys_may_change(tmp_path, capsys):
    out = tmp_path / "s"
    small = toml_text(sweep={"V0": [4.0], "friction_ratio": [1.0]}, run={"steps": 200, "thermo_every": 100})
    (tmp_path / "a.toml").write_text(small)
    assert run_main(["sweep", tmp_path / "a.toml", "--out", out, "-q"], capsys)[0] == 0
    (tmp_path / "b.toml").write_text(small.replace("V0 = [4.0]", "V0 = [4.0, 5.0]"))
    code, err = run_main(["sweep", tmp_path / "b.toml", "--out", out, "-q"], capsys)
    assert code == 2 and "holds a different sweep" in err and "[sweep] V0: [4.0] -> [4.0, 5.0]" in err
    # device / replicas_per_batch / name only say how points are computed
    (tmp_path / "c.toml").write_text(small + "replicas_per_batch = 8\nname = \"other\"\n")
    code, err = run_main(["sweep", tmp_path / "c.toml", "--out", out], capsys)
    assert code == 0 and "already done" in err
    code, err = run_main(["sweep", tmp_path / "b.toml", "--out", out, "--overwrite", "-q"], capsys)
    assert code == 0 and len(load_results(out)) == 2
    code, err = run_main(["sweep", "--resume", out, "-q"], capsys)
    assert code == 0
    code, err = run_main(["sweep", "--resume", tmp_path / "nothing", "-q"], capsys)
    assert code == 2 and "no sweep to resume" in err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.txt").write_text("x")
    code, err = run_main(["sweep", tmp_path / "a.toml", "--out", tmp_path / "other", "-q"], capsys)
    assert code == 2 and "not empty" in err


BAD = [
    ({"sweep": {"VO": [1.0]}}, "unknown key(s) ['VO'] in [sweep]; allowed: ['V0', 'friction_ratio'"),
    ({"run": {"stesp": 10}}, "unknown key(s) ['stesp'] in [run]; allowed: ['name', 'steps'"),
    ({"sweep": {"V0": []}}, "sweep key 'V0' must be a non-empty list"),
    ({"sweep": {"friction_ratio": 0.5}}, "sweep key 'friction_ratio' must be a list"),
    ({"sweep": {"V0": [1.0, -2.0]}}, "sweep key 'V0' must hold finite numbers >= 0.0, got -2.0"),
    ({"sweep": {"L": [10.0, 3.0]}}, "sweep key 'L' value 3.0:"),
    ({"sweep": {"seeds": [0, 0]}}, "sweep key 'seeds' has repeated values"),
    ({"sweep": {"n_seeds": 2}}, "'seeds' (a list) or 'n_seeds' (a count), not both"),
    ({"run": {"thermo_every": 300}}, "run key 'thermo_every' (300) must divide the number of steps (1000)"),
    ({"run": {"average_from": 5.0}}, "run key 'average_from' must be a time in [0, t_end = 1]"),
    ({"run": {"replicas_per_batch": 0}}, "run key 'replicas_per_batch' must be an integer >= 1"),
    ({"run": {"precision": "half"}}, "run key 'precision' must be one of"),
    ({"run": {"correlation_every": 150}}, "run key 'correlation_every' must be 0 (off) or a positive multiple"),
    ({"run": {"workers": 0}}, "run key 'workers' must be an integer >= 1"),
    ({"run": {"checkpoint_every": 250}}, "run key 'checkpoint_every' must be 0 (off) or a positive multiple"),
    ({"run": {"demixing_every": -100}}, "run key 'demixing_every' must be 0 (off) or a positive multiple"),
    ({"sweep": {"seed_mode": "per-point"}}, "sweep key 'seed_mode' must be one of ['shared', 'per_point']"),
]


@pytest.mark.parametrize("changes,message", BAD)
def test_config_errors_exit_2_naming_the_key(tmp_path, capsys, changes, message):
    tables = {"params": dict(BASE), "sweep": dict(SWEEP), "run": dict(RUN)}
    for t, v in changes.items():
        tables[t].update(v)
    path = tmp_path / "bad.toml"
    path.write_text(toml_text(**tables))
    code, err = run_main(["sweep", path, "--out", tmp_path / "o", "-q"], capsys)
    assert code == 2
    assert err.startswith("warplane: error:") and message in err, err
    assert not (tmp_path / "o").exists()


def test_missing_lists_and_top_level_keys(capsys):
    with pytest.raises(ValueError, match=r"\[sweep\] needs the list 'friction_ratio'"):
        SweepConfig.from_dict({"sweep": {"V0": [1.0]}, "run": {"steps": 10}})
    with pytest.raises(ValueError, match=r"allowed tables: \['params', 'sweep', 'run'\]"):
        SweepConfig.from_dict({"sweep": {"V0": [1.0], "friction_ratio": [1.0]}, "run": {"steps": 10}, "swep": {}})


def test_stored_config_reads_back_equal(straight):
    stored = SweepConfig.load(straight / "sweep.toml")
    assert stored.to_dict() == config().to_dict()


@pytest.mark.slow
def test_phase_diagram_csv_and_png_equal_the_point_files(straight, tmp_path, capsys):
    code, err = run_main(["phase-diagram", straight], capsys)
    assert code == 0 and "seed averages" in err
    assert (straight / "phase_diagram.png").stat().st_size > 1000
    with open(straight / "phase_diagram.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(sweep.CSV_COLUMNS)
    points = [json.loads(p.read_text()) for p in (straight / "points").glob("*.json")]
    assert len(rows) == 4
    for row in rows:
        mine = [p for p in points if (p["V0"], p["friction_ratio"]) == (float(row["V0"]), float(row["friction_ratio"]))]
        assert len(mine) == 2 and int(row["n_seeds"]) == 2
        assert sorted(row["seed"].split(";")) == ["0", "1"]
        for col in ("order_parameter", "order_parameter_y", "drift_velocity"):
            assert float(row[col]) == np.mean([p[col] for p in mine])       # repr round trip: exact
        assert sorted(row["phases"].split(";")) == sorted(p["phase"] for p in mine)
    pdf = tmp_path / "fig.pdf"
    assert run_main(["phase-diagram", straight, "--output", pdf, "-q"], capsys)[0] == 0
    assert pdf.read_bytes()[:4] == b"%PDF"
    code, err = run_main(["phase-diagram", straight, "--output", tmp_path / "fig.svg"], capsys)
    assert code == 2 and ".png or .pdf" in err
    code, err = run_main(["phase-diagram", tmp_path / "none"], capsys)
    assert code == 2 and "does not exist" in err


@pytest.mark.slow
def test_sigterm_stops_between_points_and_the_same_command_continues(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text(toml_text(sweep={"V0": [1.0, 2.0, 3.0, 4.0], "friction_ratio": [1.0]},
                             run={"steps": 20000, "thermo_every": 100}))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "warplane.cli", "sweep", str(cfg), "--out", str(out), "-q"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while not list((out / "points").glob("*.json")) if (out / "points").is_dir() else True:
        assert proc.poll() is None, proc.communicate()
        assert time.time() - t0 < 120
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err
    done = {p.name: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")}
    assert 1 <= len(done) < 4
    assert "in progress are checkpointed in" in err and len(list((out / "checkpoints").glob("*.npz"))) == 1
    assert run_main(["sweep", cfg, "--out", out, "-q"], capsys)[0] == 0
    assert len(load_results(out)) == 4
    assert {n: (out / "points" / n).stat().st_mtime_ns for n in done} == done


def test_example_sweep_is_valid():
    path = Path(__file__).parents[1] / "examples" / "sweeps" / "sweep.toml"
    cfg = SweepConfig.load(path)
    assert len(cfg.points()) == 20 and cfg.run.name == "sweep" and cfg.run.average_from == 100.0


@pytest.mark.slow
def test_cpu_workers_give_the_one_by_one_results_bitwise(straight, tmp_path):
    """[run] workers = 2 runs CPU points in two processes: same results, one file per point."""
    out = tmp_path / "parallel"
    summary = run_sweep(config(run={"workers": 2}), out, progress=False)
    assert len(summary["computed"]) == 8 and not summary["interrupted"]
    ref = {r["key"]: r for r in load_results(straight)}
    got = {r["key"]: r for r in load_results(out)}
    assert got.keys() == ref.keys()
    for key, r in got.items():
        for name in SCALARS:
            assert r[name] == ref[key][name], (key, name)


@pytest.mark.slow
def test_cpu_workers_stop_and_resume(tmp_path):
    out = tmp_path / "stopped"
    calls = []

    def stop_after_first():
        calls.append(1)
        return len(list((out / "points").glob("*.json"))) >= 1

    summary = run_sweep(config(run={"workers": 2}), out, progress=False, should_stop=stop_after_first)
    assert summary["interrupted"] and 1 <= len(summary["computed"]) < 8
    again = run_sweep(config(run={"workers": 2}), out, progress=False)
    assert sorted(again["skipped"]) == sorted(summary["computed"])
    assert len(again["computed"]) == 8 - len(summary["computed"])


@pytest.mark.slow
def test_workers_of_a_killed_sweep_leave_quietly(tmp_path):
    """SIGKILL of `sweep --workers 2`: its worker processes end soon, printing nothing (no
    BrokenPipeError traceback, no leaked-semaphore warning), and the same command continues."""
    path = tmp_path / "s.toml"
    path.write_text(toml_text(sweep={**SWEEP, "seeds": [0]}, run={**RUN, "steps": 200_000}))   # ~10 s a point
    out, log = tmp_path / "o", tmp_path / "stderr.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "warplane.cli", "sweep", str(path), "--out", str(out),
                                 "--workers", "2", "-q"], stderr=err, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (out / "points").is_dir():
            time.sleep(0.2)
        time.sleep(3.0)                        # the workers are computing their first points
        assert proc.poll() is None, log.read_text()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:     # the process group: the workers and the resource tracker
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.2)
        else:
            pytest.fail("the workers of the killed sweep are still running")
        time.sleep(0.5)
        assert log.read_text() == ""
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_simulation_error_survives_pickling():
    import pickle

    err = pickle.loads(pickle.dumps(wl.SimulationError("went bad at step 7", 7)))
    assert isinstance(err, wl.SimulationError) and err.step == 7 and "step 7" in str(err)


@pytest.mark.slow
def test_cli_workers_flag(tmp_path, capsys):
    path = tmp_path / "s.toml"
    run = dict(RUN)
    path.write_text(toml_text(sweep={"V0": [1.0, 4.0], "friction_ratio": [1.0], "seeds": [0]}, run=run))
    code, err = run_main(["sweep", path, "--out", tmp_path / "o", "--workers", "2", "-q"], capsys)
    assert code == 0, err
    assert len(list((tmp_path / "o" / "points").glob("*.json"))) == 2
    code, err = run_main(["sweep", path, "--out", tmp_path / "o2", "--workers", "0", "-q"], capsys)
    assert code == 2 and "--workers must be an integer >= 1" in err


@pytest.mark.slow
def test_cpu_workers_continue_a_checkpointed_point(tmp_path, straight):
    """Worker processes pick up a point's checkpoint too: the genuine one gives the uninterrupted
    results; a deliberately altered one changes that point's result (so it was really used)."""
    import shutil

    out = tmp_path / "s"
    polls = []
    run_sweep(config(), out, progress=False, should_stop=lambda: polls.append(1) or len(polls) > 15)
    (ck,) = (out / "checkpoints").glob("*.npz")
    altered = tmp_path / "altered"
    shutil.copytree(out, altered)
    with np.load(ck) as f:
        entries = {k: f[k] for k in f.files}
    entries["vh"] = entries["vh"].copy()
    entries["vh"][0, 0] += 1e-3
    with open(altered / "checkpoints" / ck.name, "wb") as fh:
        np.savez(fh, **entries)

    run_sweep(config(run={"workers": 2}), out, progress=False)
    _same_results(load_results(straight), load_results(out))
    run_sweep(config(run={"workers": 2}), altered, progress=False)
    ref = {r["key"]: r for r in load_results(straight)}
    changed = [r["key"] for r in load_results(altered) if r["drift_velocity"] != ref[r["key"]]["drift_velocity"]]
    assert changed == [ck.name.split("+")[0]]
    assert not list((out / "checkpoints").glob("*.npz")) and not list((altered / "checkpoints").glob("*.npz"))


def test_point_result_labels_a_run_that_jams_in_the_window_by_its_end_state():
    """Lanes (u_d = 4) to t = 120, then jammed (u_d = 0, Phi_y = 0.8): the averages over t >= 100 mix the
    two states, flow_stopped_at says when it stopped, and the label is the end state's."""
    p = wl.Params(L=16.0, V0=5.0)
    steps = np.arange(0, 300_001, 500)
    t = steps * p.dt
    jam = t > 120
    n = p.N
    series = {"step": steps, "time": t, "drift_velocity": np.where(jam, 0.0, 4.0),
              "order_parameter": np.where(jam, 0.1, 0.9), "order_parameter_y": np.where(jam, 0.8, 0.1),
              "kinetic_energy_x": np.where(jam, 0.0, n * 9.0), "kinetic_energy_y": np.where(jam, 0.0, n * 0.5)}
    r = sweep.point_result(sweep.StatePoint(p, 0), series, average_from=100.0)
    w = t >= 100.0
    assert r["drift_velocity"] == pytest.approx(series["drift_velocity"][w].mean())
    assert r["flow"] == pytest.approx(0.8 * 41 / 401) and r["flow"] > wl.analysis.phases.FLOW_MIN   # 41 of 401 samples flow
    assert r["flow_stopped_at"] == flow_stop_time(t, series["drift_velocity"], p.V0) > 120.0
    assert r["phase"] == "jammed" == classify_phase(series, p, t_min=100.0)
    flowing = dict(series, drift_velocity=np.full_like(t, 4.0), order_parameter=np.full_like(t, 0.9),
                   order_parameter_y=np.full_like(t, 0.1))
    r = sweep.point_result(sweep.StatePoint(p, 0), flowing, average_from=100.0)
    assert r["flow_stopped_at"] is None and r["phase"] == "lane"


@pytest.mark.slow
def test_relabel_recomputes_point_files_from_their_series_and_keeps_run_details(tmp_path, capsys):
    out = tmp_path / "s"
    run_sweep(config(run={"correlation_every": 200}), out, progress=False)
    before = {r["key"]: r for r in load_results(out)}
    assert all("device" in r and r["cyy_frames"] == 3 for r in before.values())   # run details, C_yy zeros
    code, err = run_main(["phase-diagram", out, "--relabel"], capsys)
    assert code == 0 and "0 point file(s) rewritten" in err      # this version wrote them: nothing to change
    # a file as an older classification might have left it: another label, another stop time, a C_yy zero
    key = next(iter(before))
    path = out / "points" / f"{key}.json"
    stale = dict(before[key], phase="gas" if before[key]["phase"] != "gas" else "lane", flow_stopped_at=1.23)
    path.write_text(json.dumps(stale))
    code, err = run_main(["phase-diagram", out, "--relabel"], capsys)
    assert code == 0 and f"relabelled {key}: {stale['phase']} -> {before[key]['phase']}" in err
    assert "1 point file(s) rewritten" in err
    assert {r["key"]: r for r in load_results(out)} == before      # recomputed = as first written, bit for bit
    rows = list(csv.DictReader(open(out / "phase_diagram.csv")))
    assert len(rows) == 4


@pytest.mark.slow
def test_relabel_splits_the_new_label_by_the_stored_psi(tmp_path, capsys):
    """A relabel recomputes phase_demixing from the new label and the point file's stored psi (a stale
    phase_demixing beside a corrected phase would be read by sweep.point_phase)."""
    out = tmp_path / "s"
    run_sweep(config(run={"demixing_every": 200}), out, progress=False)
    before = {r["key"]: r for r in load_results(out)}
    assert all("species_demixing" in r and "phase_demixing" in r for r in before.values())
    key = next(iter(before))
    path = out / "points" / f"{key}.json"
    wrong = "gas" if before[key]["phase"] != "gas" else "lane"
    path.write_text(json.dumps(dict(before[key], phase=wrong, phase_demixing=wrong)))
    code, err = run_main(["phase-diagram", out, "--relabel"], capsys)
    assert code == 0 and "1 point file(s) rewritten" in err
    assert {r["key"]: r for r in load_results(out)} == before      # phase_demixing too, as first written


def test_point_files_name_the_hardware(tmp_path):
    """Each point file records the device's hardware name (the card on CUDA), so results of several
    machines can be told apart; the CPU gives its architecture, as Warp names it."""
    import warp as wp

    from warplane import _warp

    _warp.init()
    cfg = SweepConfig.from_dict({"params": {"L": 10.0, "init_steps": 50}, "sweep": {"V0": [3.0], "friction_ratio": [1.0]},
                                 "run": {"steps": 200, "thermo_every": 50}})
    run_sweep(cfg, tmp_path / "d", progress=False)
    (r,) = load_results(tmp_path / "d")
    assert r["device"] == "cpu" and r["device_name"] == wp.get_device("cpu").name and r["device_name"]


# ------------------------------------------------------------------------------------ run_points' settings
def test_run_points_takes_batch_settings_or_the_earlier_arguments():
    from warplane.sweep import BatchSettings

    pts = config().points()[:1]
    new = run_points(pts, BatchSettings("cpu", 200, 100, 0.1))
    _same_results(new, run_points(pts, "cpu", 200, 100, 0.1))
    assert new[0]["steps"] == 200
    with pytest.raises(TypeError, match="takes no other arguments"):
        run_points(pts, BatchSettings("cpu", 200, 100, 0.1), 100)
    with pytest.raises(ValueError, match="replicas_per_batch must be an integer >= 1, got 0"):
        BatchSettings("cpu", 200, 100, 0.1, replicas_per_batch=0)
    with pytest.raises(ValueError, match=r"thermo_every \(300\) must divide steps \(200\)"):
        run_points(pts, "cpu", 200, 300, 0.1)
    rc = config(run={"replicas_per_batch": 8, "checkpoint_every": 200}).run
    bs = BatchSettings.from_run(rc, checkpoint_dir="ck")
    assert (bs.device, bs.steps, bs.thermo_every, bs.average_from, bs.replicas_per_batch, bs.checkpoint_every,
            bs.checkpoint_dir) == ("cpu", 1000, 100, rc.average_from, 1, 200, "ck")    # one point a batch on CPU
    assert BatchSettings.from_run(dataclasses.replace(rc, device="cuda")).replicas_per_batch == 8


def test_read_phase_csv_is_deprecated_and_still_reads(tmp_path):
    path = tmp_path / "phase_diagram.csv"
    path.write_text(",".join(sweep.CSV_COLUMNS) + "\n4.0,1.0,1.0,10.0,0;1,2,0.5,0.25,0.125,lane,lane;gas\n")
    with pytest.warns(DeprecationWarning, match="read_phase_csv is deprecated"):
        rows = sweep.read_phase_csv(path)
    assert rows == [{"V0": 4.0, "friction_ratio": 1.0, "ax": 1.0, "L": 10.0, "seed": "0;1", "n_seeds": 2,
                     "order_parameter": 0.5, "order_parameter_y": 0.25, "drift_velocity": 0.125, "phase": "lane",
                     "phases": "lane;gas"}]


# ------------------------------------------------------------------------------------ seed_mode ----------
def small(seed_mode=None, **run) -> SweepConfig:
    """2 points (V0 = 1, 4) of seed 0, 200 steps."""
    sw = {"V0": [1.0, 4.0], "friction_ratio": [1.0], "seeds": [0]}
    if seed_mode is not None:
        sw["seed_mode"] = seed_mode
    return config(sweep=sw, run={"steps": 200, "thermo_every": 100, **run})


def test_demixing_every_is_written_only_when_on_and_reads_back():
    import tomllib

    plain = small()
    assert plain.run.demixing_every == 0 and "demixing_every" not in plain.to_toml()
    dmx = plain.replace_run(demixing_every=200)
    assert "demixing_every = 200" in dmx.to_toml()
    assert SweepConfig.from_dict(tomllib.loads(dmx.to_toml()), name="t") == dmx
    assert plain.differences(dmx) == ["[run] demixing_every: 0 -> 200"]    # it defines results


def test_seed_mode_is_validated_stored_and_shared_by_default():
    import tomllib

    for bad in ("per-point", "", 1, True, ["per_point"]):
        with pytest.raises(ValueError, match=r"sweep key 'seed_mode' must be one of \['shared', 'per_point'\].*got"):
            small(bad)
    shared, per = small(), small("per_point")
    assert shared.seed_mode == "shared" == small("shared").seed_mode and per.seed_mode == "per_point"
    assert all(pt.run_seed == pt.seed == 0 for pt in shared.points())
    assert "seed_mode" not in shared.to_toml()             # the sweep.toml of a default sweep is unchanged
    assert 'seed_mode = "per_point"' in per.to_toml()
    assert SweepConfig.from_dict(tomllib.loads(per.to_toml()), name="t") == per
    assert SweepConfig.from_dict(tomllib.loads(shared.to_toml()), name="t") == shared
    with pytest.raises(ValueError, match="seed_mode must be one of"):
        sweep.StatePoint(shared.params, 0, "random")


def test_derived_seeds_are_fixed_numbers_of_the_seed_and_the_point():
    from warplane.sweep import derive_seed

    # pinned: the same in every process (no salted hash()), on every machine and in every later version
    assert derive_seed(0, 1.0, 0.2, 1.0, 10.0) == 1728928865
    assert derive_seed(0, 4.0, 0.2, 1.0, 10.0) == 1422256837
    assert derive_seed(1, 1.0, 0.2, 1.0, 10.0) == 3585600920
    assert derive_seed(0, 1, 0.2, 1, 10) == 1728928865          # ints and floats of a point: one point
    pts = config(sweep={"seed_mode": "per_point", "L": [10.0, 12.0], "ax": [1.0, 2.0]}).points()
    seeds = [pt.run_seed for pt in pts]
    assert len(set(seeds)) == len(pts) == 32 and all(0 <= s < 2 ** 32 for s in seeds)
    assert seeds == [pt.run_seed for pt in config(sweep={"seed_mode": "per_point", "L": [10.0, 12.0],
                                                          "ax": [1.0, 2.0]}).points()]
    pt = pts[5]
    assert pt.run_seed == derive_seed(pt.seed, pt.params.V0, pt.params.friction_ratio, pt.params.ax, pt.params.L)


def test_per_point_gives_each_point_of_a_seed_its_own_initial_state():
    """The initial protocol does not depend on V0 (a_x = a_y = V0 = 0 in it): under "shared" the two
    points of seed 0 start from one state, under "per_point" from two; run_points starts each from
    its run_seed and the point file records the derived seed next to the seed."""
    from warplane.sweep import BatchSettings

    for mode in ("shared", "per_point"):
        a, b = small(mode).points()
        starts = [wl.Simulation(pt.params, seed=pt.run_seed) for pt in (a, b)]
        sa, sb = (sim.snapshot() for sim in starts)
        # (the full-step velocity of a snapshot is v_{n-1/2} half-kicked with the point's own drive and
        # friction: equal to rounding at t = 0 where the configurations are equal)
        same = (np.array_equal(sa.positions, sb.positions) and np.array_equal(sa.species, sb.species)
                and np.allclose(sa.velocities, sb.velocities, rtol=0.0, atol=1e-12))
        assert same == (mode == "shared"), mode
        got = {}
        run_points([a, b], BatchSettings("cpu", 200, 100, 0.1), on_done=lambda r, s: got.update({r["key"]: (r, s)}))
        for pt, sim in zip((a, b), starts):
            r, series = got[pt.key]
            first = sim.thermo()                               # the step-0 row: the point started there
            assert {k: series[k][0] for k in first} == first, (mode, pt.key)
            assert r["seed"] == 0
            if mode == "shared":
                assert "seed_mode" not in r and "derived_seed" not in r
            else:
                assert r["seed_mode"] == "per_point" and r["derived_seed"] == pt.run_seed != 0
        assert (got[a.key][1]["order_parameter"][0] == got[b.key][1]["order_parameter"][0]) == (mode == "shared")


def test_sweep_is_not_resumed_with_another_seed_mode(tmp_path):
    out, per = tmp_path / "shared", tmp_path / "per"
    run_sweep(small(), out, progress=False)
    with pytest.raises(ValueError, match=r"holds a different sweep \(\[sweep\] seed_mode: 'shared' -> 'per_point'\)"):
        run_sweep(small("per_point"), out, progress=False)
    run_sweep(small("per_point"), per, progress=False)
    with pytest.raises(ValueError, match=r"\[sweep\] seed_mode: 'per_point' -> 'shared'"):
        run_sweep(small(), per, progress=False)
    # resumed from its sweep.toml it stays per_point: nothing to compute, nothing to relabel
    again = run_sweep(SweepConfig.load(per / "sweep.toml"), per, progress=False)
    assert again["computed"] == [] and len(again["skipped"]) == 2
    assert sweep.relabel_points(per) == []
    first = {r["key"]: r for r in load_results(per)}
    # run again from scratch: the same derived seeds, the same results bit for bit
    run_sweep(small("per_point"), per, progress=False, overwrite=True)
    for r in load_results(per):
        assert r["derived_seed"] == first[r["key"]]["derived_seed"]
        assert all(r[k] == first[r["key"]][k] for k in SCALARS)
    shared = {r["key"]: r for r in load_results(out)}
    assert all(r["order_parameter"] != shared[r["key"]]["order_parameter"] for r in first.values())


def test_per_point_sweep_stopped_mid_point_continues_from_its_checkpoint_bitwise(tmp_path):
    """The batch checkpoint of a per_point point holds its derived seed; the resumed sweep ends with
    the uninterrupted one's results."""
    from warplane.io import read_checkpoint

    per = small("per_point", steps=1000)
    run_sweep(per, tmp_path / "straight", progress=False)
    out = tmp_path / "s"
    polls = []
    summary = run_sweep(per, out, progress=False, should_stop=lambda: polls.append(1) or len(polls) > 5)
    assert summary["interrupted"] and summary["computed"] == []
    (ck,) = (out / "checkpoints").glob("*.npz")
    state, extra = read_checkpoint(ck)
    assert 0 < state["step"] < 1000 and state["seeds"] == [per.points()[0].run_seed]
    assert extra["sweep_batch"]["run_seeds"] == [per.points()[0].run_seed]
    assert len(run_sweep(per, out, progress=False)["computed"]) == 2
    _same_results(load_results(tmp_path / "straight"), load_results(out))
    assert not list((out / "checkpoints").glob("*.npz"))


@pytest.mark.slow
def test_per_point_seeds_are_the_same_in_worker_processes_and_ensemble_batches(tmp_path):
    from warplane.sweep import BatchSettings

    cfg = small("per_point")
    run_sweep(cfg, tmp_path / "one", progress=False)
    run_sweep(cfg.replace_run(workers=2), tmp_path / "two", progress=False)
    batched = run_points(cfg.points(), BatchSettings("cpu", 200, 100, cfg.run.average_from, replicas_per_batch=2))
    assert [r["replicas_in_batch"] for r in batched] == [2, 2]
    ref = load_results(tmp_path / "one")
    _same_results(ref, load_results(tmp_path / "two"))
    for got in (load_results(tmp_path / "two"), batched):
        for r, q in zip(got, ref):
            assert (r["seed"], r["seed_mode"], r["derived_seed"]) == (q["seed"], q["seed_mode"], q["derived_seed"])
            assert r["order_parameter"] == q["order_parameter"] and r["order_parameter_y"] == q["order_parameter_y"]
            assert r["drift_velocity"] == pytest.approx(q["drift_velocity"], rel=1e-12, abs=1e-14)


def test_sort_every_reaches_the_points_and_changes_no_result(tmp_path):
    """[run] sort_every: validated, passed to each point's simulation (the point file records it), kept
    out of sweep.toml when not given; the sorted points are the unsorted ones bit for bit (positions and
    the integer strip counts; the drift, a sum over the slots, to round-off), and a change on resume
    is accepted (an execution key)."""
    base = {"params": {"L": 10.0, "init_steps": 100, "V0": 4.0}, "sweep": {"V0": [4.0], "friction_ratio": [0.5],
                                                                               "seeds": [0]},
            "run": {"steps": 400, "thermo_every": 100, "precision": "float64"}}
    with pytest.raises(ValueError, match="sort_every"):
        SweepConfig.from_dict({**base, "run": {**base["run"], "sort_every": -1}}, name="t")
    plain = SweepConfig.from_dict(base, name="t")
    assert plain.run.sort_every is None and "sort_every" not in plain.to_toml()
    cfg = SweepConfig.from_dict({**base, "run": {**base["run"], "sort_every": 100}}, name="t")
    assert cfg.run.sort_every == 100 and "sort_every = 100" in cfg.to_toml()
    stored = tmp_path / "s.toml"
    stored.write_text(cfg.to_toml())
    assert SweepConfig.load(stored).run.sort_every == 100
    assert cfg.differences(plain) == []
    run_sweep(plain, tmp_path / "a", progress=False)
    run_sweep(cfg, tmp_path / "b", progress=False)
    (ra,), (rb,) = load_results(tmp_path / "a"), load_results(tmp_path / "b")
    assert "sort_every" not in ra and rb["sort_every"] == 100
    assert rb["order_parameter"] == ra["order_parameter"]
    assert rb["drift_velocity"] == pytest.approx(ra["drift_velocity"], rel=1e-12)
    sweep.prepare_directory(plain, tmp_path / "b")   # a resume with another sort_every: accepted


def test_point_files_hold_the_energy_balance_the_transverse_coherence_and_the_demixing(tmp_path):
    """Each point's window means of eq. (ene) against numpy on its stored series, its transverse
    coherence and its species demixing against TransverseCoherence and SpeciesDemixing over the same
    frames (snapshots re-run separately); a point stopped mid-run continues to the same values bit for
    bit."""
    from warplane.analysis import SpeciesDemixing, TransverseCoherence

    data = {"params": {"L": 10.0, "init_steps": 100, "V0": 4.0}, "sweep": {"V0": [4.0], "friction_ratio": [0.5],
                                                                               "seeds": [0]},
            "run": {"steps": 1200, "thermo_every": 100, "correlation_every": 200, "average_from": 0.4,
                    "demixing_every": 400}}
    cfg = SweepConfig.from_dict(data, name="t")
    run_sweep(cfg, tmp_path / "a", progress=False)
    (r,) = load_results(tmp_path / "a")
    s = load_series(tmp_path / "a", r["key"])
    p = cfg.points()[0].params
    w = s["time"] >= 0.4 - 1e-9
    n = p.N
    ud = s["drift_velocity"][w]
    assert r["work_rate"] == pytest.approx(p.ax * p.V0 * ud.mean(), rel=1e-12)
    assert r["housekeeping_rate"] == pytest.approx(p.ax * np.mean(ud ** 2), rel=1e-12)
    qx = p.ax * (2 * s["kinetic_energy_x"][w] / p.mass / n - ud ** 2)
    qy = p.ay * 2 * s["kinetic_energy_y"][w] / p.mass / n
    assert r["excess_rate_x"] == pytest.approx(qx.mean(), rel=1e-10)
    assert r["excess_rate_y"] == pytest.approx(qy.mean(), rel=1e-10) and r["excess_rate_y"] > 0
    # the coherence over the frames at t = 0.4, 0.6, ..., 1.2 of the same trajectory
    sim = wl.Simulation(p, seed=0)
    coh, dmx = TransverseCoherence(cell_size=2.0), SpeciesDemixing()
    for _ in range(5):
        sim.run(400 if sim.step == 0 else 200)
        coh.accumulate(sim.snapshot())
        if sim.step % 400 == 0:         # the demixing frames: t = 0.4, 0.8, 1.2
            dmx.accumulate(sim.snapshot())
    assert r["transverse_coherence_frames"] == 5 == coh.n_frames
    assert r["transverse_coherence"] == coh.coherence and r["transverse_coherence_error"] == coh.null_error
    assert r["species_demixing_frames"] == 3 == dmx.n_frames and r["species_demixing_shell"] == 1.5
    assert r["species_demixing"] == dmx.demixing and abs(r["species_demixing"]) < 0.2   # still mixed at t <= 1.2
    assert r["species_demixing_error"] is None             # fewer than 2 blocks of 5 frames
    # stopped after 700 steps (checkpointed, frames at 400 and 600 inside), then continued
    polls = []
    ck_cfg = cfg.replace_run(checkpoint_every=100)
    summary = run_sweep(ck_cfg, tmp_path / "b", progress=False, should_stop=lambda: polls.append(1) or len(polls) > 8)
    (ck,) = (tmp_path / "b" / "checkpoints").glob("*.npz")
    with np.load(ck) as z:
        assert summary["interrupted"] and any(k.startswith("extra__coh0__") for k in z.files)
        done = int(z["extra__series__step"].ravel()[-1])       # where it stopped, inside the run
        assert 400 <= done < 1200 and z["extra__dmx0__n_frames"] == done // 400
    run_sweep(ck_cfg, tmp_path / "b", progress=False)
    (rb,) = load_results(tmp_path / "b")
    _same_results([r], [rb])
    assert rb["transverse_coherence_error"] == r["transverse_coherence_error"]
