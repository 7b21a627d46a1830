"""Sweeps on a Dask cluster (warplane.sweep.dask_runner): --scheduler / [run] scheduler / run_sweep(client=)
give the point files of the in-process sweep bit for bit; resume, failure records, worker deaths."""

import functools
import json
import logging
import os
import sys
import threading
import time
import types
import uuid
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from warplane import cli, sweep
from warplane.sweep import dask_runner as sweep_dask
from warplane.sweep import SweepConfig, load_failures, load_results, run_sweep
from warplane.sweep.dask_runner import parse_scheduler

import test_sweep

#: Why a test that needs Dask is skipped without it.
NEEDS_DASK = 'needs dask and distributed, the "dask" extra: pip install -e ".[dask]"'

BASE = {"L": 10.0, "init_steps": 200}
SWEEP = {"V0": [1.0, 4.0], "friction_ratio": [0.2, 1.0], "seeds": [0]}        # 4 points, N = 100
RUN = {"steps": 1000, "thermo_every": 100}


def config(**changes) -> SweepConfig:
    data = {"params": dict(BASE), "sweep": dict(SWEEP), "run": dict(RUN)}
    for table, values in changes.items():
        data[table].update(values)
    return SweepConfig.from_dict(data, name="t")


def toml_text(params=BASE, sweep=SWEEP, run=RUN) -> str:
    """test_sweep's config text with this file's defaults (4 points)."""
    return test_sweep.toml_text(params, sweep, run)


def run_main(args, capsys):
    code = cli.main([str(a) for a in args])
    _, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return code, err


def same_point_files(a: Path, b: Path) -> None:
    """Equal point files: every JSON value but the wall time, every series bit for bit."""
    fa, fb = sorted((a / "points").glob("*")), sorted((b / "points").glob("*"))
    assert [f.name for f in fa] == [f.name for f in fb] and fa
    for f in fa:
        g = b / "points" / f.name
        if f.suffix == ".json":
            x, y = json.loads(f.read_text()), json.loads(g.read_text())
            x.pop("batch_wall_seconds"), y.pop("batch_wall_seconds")
            assert x == y, f.name
        else:
            with np.load(f) as za, np.load(g) as zb:
                assert za.files == zb.files
                for k in za.files:
                    assert za[k].dtype == zb[k].dtype and np.array_equal(za[k], zb[k]), (f.name, k)


# ------------------------------------------------------------------------------------ no dask needed
def test_scheduler_forms_and_errors_name_the_option():
    assert parse_scheduler("") is None and parse_scheduler("none") is None and parse_scheduler(None) is None
    assert parse_scheduler("local:3") == sweep_dask.SchedulerSpec("local", n_workers=3)
    assert parse_scheduler("local-cuda").kind == "local-cuda"
    assert parse_scheduler("tcp://10.0.0.1:8786").address == "tcp://10.0.0.1:8786"
    for bad in ("local:0", "local:x", "localhost:8786", "8786", "local", "cuda"):
        with pytest.raises(ValueError, match=r"--scheduler .*tcp://HOST:PORT.*local:N.*local-cuda"):
            parse_scheduler(bad)


def test_run_key_scheduler_is_validated_stored_and_may_change_on_resume():
    with pytest.raises(ValueError, match=r"run key 'scheduler'.*local:N"):
        config(run={"scheduler": "somewhere"})
    with pytest.raises(ValueError, match=r"run key 'scheduler' must be a string"):
        config(run={"scheduler": 2})
    cfg = config(run={"scheduler": "local:2"})
    assert cfg.run.scheduler == "local:2" and config().run.scheduler == ""
    assert SweepConfig.from_dict(__import__("tomllib").loads(cfg.to_toml()), name="t") == cfg
    assert cfg.differences(config()) == []          # an execution key


def test_cli_scheduler_validation(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(toml_text())
    for bad in ("local:0", "127.0.0.1:8786"):
        code, err = run_main(["sweep", path, "--out", tmp_path / "o", "--scheduler", bad, "-q"], capsys)
        assert code == cli.EXIT_USAGE and "--scheduler" in err and "tcp://HOST:PORT" in err and "local:N" in err
        assert not (tmp_path / "o").exists()


def test_scheduler_forms_python_would_misread_are_warplane_errors(tmp_path, capsys):
    """A non-ASCII digit (int() accepts none of them as a count) and an inproc:// address (a
    scheduler of the same process, which a sweep cannot start): warplane's message, not Python's."""
    path = tmp_path / "s.toml"
    path.write_text(toml_text())
    for bad, message in (("local:\u00b2", "--scheduler local:N needs a number of workers N >= 1, got 'local:\u00b2'"),
                         ("local:\u0663", "needs a number of workers"),
                         ("inproc://x", "an inproc:// address reaches a scheduler in the same process only")):
        code, err = run_main(["sweep", path, "--out", tmp_path / "o", "--scheduler", bad, "-q"], capsys)
        assert code == cli.EXIT_USAGE and err.startswith("warplane: error: --scheduler ") and message in err, err
        assert "tcp://HOST:PORT" in err and not (tmp_path / "o").exists()
        with pytest.raises(ValueError, match="run key 'scheduler'"):
            config(run={"scheduler": bad})


@pytest.mark.slow
def test_local_cuda_without_dask_cuda_or_gpu_is_a_clear_error(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed", reason=NEEDS_DASK)
    import warp as wp

    if wp.get_cuda_device_count() > 0:
        pytest.skip("a GPU is present")
    path = tmp_path / "s.toml"
    path.write_text(toml_text(run={**RUN, "device": "cuda"}))
    monkeypatch.setitem(sys.modules, "dask_cuda", None)          # not installed
    code, err = run_main(["sweep", path, "--out", tmp_path / "o", "--scheduler", "local-cuda", "-q"], capsys)
    assert code == cli.EXIT_USAGE and "local-cuda needs dask-cuda" in err and "pip install dask-cuda" in err
    monkeypatch.setitem(sys.modules, "dask_cuda", types.ModuleType("dask_cuda"))   # installed, no GPU
    code, err = run_main(["sweep", path, "--out", tmp_path / "o", "--scheduler", "local-cuda", "-q"], capsys)
    assert code == cli.EXIT_USAGE and "one worker per GPU" in err and "no CUDA device" in err


def test_without_dask_only_the_scheduler_needs_it(tmp_path, capsys, monkeypatch):
    """dask is an extra: the sweep module imports without it, and --scheduler says how to install it."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    path = tmp_path / "s.toml"
    path.write_text(toml_text())
    assert config(run={"scheduler": "local:2"}).run.scheduler == "local:2"      # validated without dask
    code, err = run_main(["sweep", path, "--out", tmp_path / "o", "--scheduler", "local:2", "-q"], capsys)
    assert code == cli.EXIT_USAGE and "--scheduler needs dask and distributed" in err and '.[dask]' in err


@pytest.mark.slow
def test_a_failing_replica_of_a_batch_is_found_and_the_others_kept(monkeypatch):
    """run_batch (the task) catches SimulationError: a batch of two that fails (here: made to fail as
    a batch) is run point by point, giving the good point's result as run alone and a failure
    record of the point that blows up (V0 = 1000 at dt = 0.005)."""
    import warplane as wl

    good, bad = config(params={"dt": 0.005}, sweep={"V0": [1.0, 1000.0], "friction_ratio": [1.0]}).points()
    real = sweep.run_points

    def run_points(points, *args, **kwargs):
        if len(points) > 1:
            raise wl.SimulationError("state point(s) ...: simulation went bad at step 35", 35)
        return real(points, *args, **kwargs)

    monkeypatch.setattr(sweep_dask, "run_points", run_points)
    rc = config().run
    settings = {"device": "cpu", "steps": rc.steps, "thermo_every": rc.thermo_every, "average_from": rc.average_from,
                "precision": None, "skin": rc.skin, "correlation_every": 0, "checkpoint_every": 0,
                "checkpoint_dir": None, "sweep_file": "/nonexistent/sweep.toml"}
    got = sweep_dask.run_batch([good, bad], settings)
    alone = sweep_dask.run_batch([good], settings)
    assert [r["key"] for r, _ in got["done"]] == [good.key] and [f["key"] for f in got["failed"]] == [bad.key]
    (res, ser), ((ref, ref_ser),) = got["done"][0], alone["done"]
    assert {k: v for k, v in res.items() if k != "batch_wall_seconds"} == {
        k: v for k, v in ref.items() if k != "batch_wall_seconds"}
    assert all(np.array_equal(ser[k], ref_ser[k]) for k in ref_ser)
    record = got["failed"][0]
    assert record["phase"] == "failed" and "went bad" in record["error"] and record["error_step"] >= 1
    assert record["format"] == sweep.POINT_FORMAT and record["steps"] == rc.steps


class _FakeFuture:
    """A Dask future seen by run_on_dask: its status, then (as the scheduler recomputes it) the next."""

    def __init__(self, key, statuses, result):
        self.key, self.statuses, self._result = key, list(statuses), result

    @property
    def status(self):
        return self.statuses[0]

    def done(self):
        return self.status in ("finished", "error", "cancelled")

    def result(self):
        return self._result

    def exception(self):
        return None

    def release(self):
        pass


class _FakeAsCompleted:
    """distributed.as_completed over _FakeFutures: a re-added future comes back with its next status."""

    def __init__(self, futures):
        self.queue = list(futures)

    def is_empty(self):
        return not self.queue

    def next_batch(self, block=False):
        got, self.queue = self.queue, []
        return got

    def add(self, f):
        f.statuses.pop(0)
        self.queue.append(f)


def _fake_dask_run(monkeypatch, statuses):
    """run_on_dask over one point whose task's future goes through ``statuses``; (its return, the
    results stored)."""
    distributed = pytest.importorskip("distributed", reason=NEEDS_DASK)

    pt = config().points()[0]
    fut = _FakeFuture("k", statuses, {"done": [({"key": pt.key}, {})], "failed": []})
    client = types.SimpleNamespace(submit=lambda *a, **k: fut, cancel=lambda fs: None, cluster=None)
    monkeypatch.setattr(distributed, "as_completed", _FakeAsCompleted)
    done = []
    res = sweep_dask.run_on_dask(client, [pt], config().run, Path("."), lambda r, s: done.append(r["key"]),
                                 lambda rec: None, progress=False)
    return res, done, pt.key


def test_a_result_lost_with_its_worker_is_waited_for_until_computed_again(monkeypatch):
    """A task whose result died with its worker (future status "lost": it had finished, the scheduler
    recomputes it for the client that holds it) is waited for again, not reported as a task that
    raised (the flaky 'its task raised NoneType: None' of a worker killed at the end of a task); after
    MAX_RESULT_LOSSES losses its points are lost, with that reason."""
    res, done, key = _fake_dask_run(monkeypatch, ["lost", "lost", "finished"])
    assert res == {"lost": {}, "stopped": False} and done == [key]
    n = sweep_dask.MAX_RESULT_LOSSES
    res, done, key = _fake_dask_run(monkeypatch, ["lost"] * (n + 1))
    assert done == [] and "lost with its worker" in res["lost"][key] and f"{n + 1} times" in res["lost"][key]


def test_sweep_dask_is_a_deprecated_alias_of_the_dask_runner(monkeypatch):
    import importlib

    import warplane

    monkeypatch.delitem(sys.modules, "warplane.sweep_dask", raising=False)
    monkeypatch.delattr(warplane, "sweep_dask", raising=False)
    with pytest.warns(DeprecationWarning, match=r"warplane.sweep_dask is deprecated: import warplane.sweep.dask_runner"):
        old = importlib.import_module("warplane.sweep_dask")
    assert old is sweep_dask and old.run_batch is sweep_dask.run_batch and old.parse_scheduler is parse_scheduler


# ------------------------------------------------------------------------------------ on a LocalCluster
@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed", reason=NEEDS_DASK)
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])     # the wrapped tasks below
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = distributed.Client(cluster, timeout=120)
    try:
        yield c
    finally:
        c.close(timeout=60)
        cluster.close(timeout=60)
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The in-process sweep of the 4 points (the reference)."""
    out = tmp_path_factory.mktemp("straight")
    run_sweep(config(), out, progress=False)
    return out


def counting_task(marks, points, settings):
    """The real task, leaving one file per attempt in ``marks``."""
    from warplane.sweep import dask_runner as sd

    Path(marks, f"{points[0].key}.{uuid.uuid4().hex}").touch()
    return sd.run_batch(points, settings)


def dying_task(marks, victim, points, settings):
    """The real task; the attempt at ``victim`` kills its worker once its checkpoint is written, the
    first time only.  The next attempt notes whether it found that checkpoint."""
    from warplane.sweep import dask_runner as sd

    if points[0].key == victim:
        ck = Path(settings["checkpoint_dir"]) / f"{victim}+1.npz"
        first = Path(marks, "died")
        if not first.exists():
            first.touch()

            def kill():
                while not ck.exists():
                    time.sleep(0.005)
                os._exit(1)

            threading.Thread(target=kill, daemon=True).start()
        else:
            Path(marks, f"retried-with-checkpoint={ck.exists()}").touch()
    return sd.run_batch(points, settings)


def always_dying_task(victim, points_dir, points, settings):
    """The real task; the one at ``victim`` waits for the other three points to be stored (so that no
    other task waits on its worker, which the scheduler would suspect too) and kills its worker."""
    from warplane.sweep import dask_runner as sd

    if points[0].key == victim:
        t0 = time.monotonic()
        while len(list(Path(points_dir).glob("*.json"))) < 3 and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        os._exit(1)
    return sd.run_batch(points, settings)


@pytest.mark.slow
def test_client_sweep_gives_the_in_process_point_files_bitwise(client, straight, tmp_path, capsys):
    summary = run_sweep(config(), tmp_path / "d", client=client, progress=True)
    assert len(summary["computed"]) == 4 and not summary["interrupted"] and not summary["failed"]
    same_point_files(straight, tmp_path / "d")
    err = capsys.readouterr().err
    assert "4/4" in err and "point" in err                         # the bar over points
    assert f"dashboard {client.dashboard_link}" in err


@pytest.mark.slow
def test_per_point_seeds_on_dask_give_the_in_process_point_files_bitwise(client, tmp_path):
    per = config(sweep={"seed_mode": "per_point"})
    run_sweep(per, tmp_path / "here", progress=False)
    summary = run_sweep(per, tmp_path / "d", client=client, progress=False)
    assert len(summary["computed"]) == 4 and not summary["failed"]
    same_point_files(tmp_path / "here", tmp_path / "d")
    assert [r["derived_seed"] for r in load_results(tmp_path / "d")] == [pt.run_seed for pt in per.points()]


@pytest.mark.slow
def test_cli_scheduler_local_2_gives_the_in_process_point_files_bitwise(straight, tmp_path, capsys):
    pytest.importorskip("distributed", reason=NEEDS_DASK)
    path = tmp_path / "s.toml"
    path.write_text(toml_text())
    code, err = run_main(["sweep", path, "--out", tmp_path / "o", "--scheduler", "local:2"], capsys)
    assert code == 0, err
    assert "local Dask cluster of 2 worker" in err and "dashboard http" in err and "4/4" in err
    same_point_files(straight, tmp_path / "o")
    assert 'scheduler = "local:2"' in (tmp_path / "o" / "sweep.toml").read_text()


@pytest.mark.slow
def test_run_key_scheduler_sends_the_sweep_to_dask(client, straight, tmp_path, monkeypatch):
    """[run] scheduler alone (no client=, no --scheduler) opens that scheduler."""
    opened = []

    @contextmanager
    def fake_connect(spec, device="cpu", what="--scheduler", timeout=60.0, quiet=False):
        opened.append((spec, what, quiet))
        yield client

    monkeypatch.setattr(sweep_dask, "connect", fake_connect)
    summary = run_sweep(config(run={"scheduler": "tcp://127.0.0.1:1"}), tmp_path / "d", progress=False)
    assert opened == [(sweep_dask.SchedulerSpec("address", address="tcp://127.0.0.1:1"), "run key 'scheduler'",
                       True)]                                       # progress=False: Dask's warnings off
    assert len(summary["computed"]) == 4
    same_point_files(straight, tmp_path / "d")


@pytest.mark.slow
def test_interrupted_dask_sweep_resumes_skipping_finished_points(client, tmp_path, monkeypatch):
    """Stopped once a point is stored and another is half-way (its checkpoint exists): the running
    tasks are told to stop and checkpoint; the resumed sweep skips the stored points, continues the
    checkpointed ones and gives the uninterrupted sweep's files bit for bit."""
    monkeypatch.setattr(sweep_dask, "STOP_POLL_SECONDS", 0.02)
    monkeypatch.setattr(sweep_dask, "WAIT_POLL_SECONDS", 0.01)   # the client sees the stop condition at once
    cfg = config(run={"steps": 4000, "checkpoint_every": 200})    # and the half-way points have time to stop
    out = tmp_path / "d"

    def stop():
        return (len(list((out / "points").glob("*.json"))) >= 1
                and any(p.suffix == ".npz" for p in (out / "checkpoints").glob("*")))

    summary = run_sweep(cfg, out, client=client, progress=False, should_stop=stop)
    assert summary["interrupted"] and 1 <= len(summary["computed"]) < 4 and not summary["lost"], summary
    checkpoints = list((out / "checkpoints").glob("*.npz"))
    assert checkpoints and all(p.name.split("+")[0] not in summary["computed"] for p in checkpoints)
    again = run_sweep(cfg, out, client=client, progress=False, resume=True)
    assert sorted(again["skipped"]) == sorted(summary["computed"])
    assert sorted(again["computed"] + again["skipped"]) == sorted(pt.key for pt in cfg.points())
    run_sweep(cfg, tmp_path / "ref", progress=False)
    same_point_files(tmp_path / "ref", out)


@pytest.mark.slow
def test_simulation_error_is_recorded_as_the_points_failure_and_not_retried(client, tmp_path, capsys, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setattr(sweep_dask, "_task", functools.partial(counting_task, str(marks)))

    @contextmanager
    def fake_connect(spec, device="cpu", what="--scheduler", timeout=60.0, quiet=False):
        yield client

    monkeypatch.setattr(sweep_dask, "connect", fake_connect)
    path = tmp_path / "s.toml"
    path.write_text(toml_text(params={**BASE, "dt": 0.005}, sweep={"V0": [1.0, 1000.0], "friction_ratio": [1.0],
                                                                   "seeds": [0]}))
    out = tmp_path / "o"
    code, err = run_main(["sweep", path, "--out", out, "--scheduler", "local:2", "-q"], capsys)
    bad = "V0=1000.0_ar=1.0_ax=1.0_L=10.0_seed=0"
    assert code == cli.EXIT_RUN and f"state point(s) {bad}: simulation went bad" in err and "recorded as failed" in err
    attempts = sorted(p.name.rsplit(".", 1)[0] for p in marks.iterdir())
    assert attempts == sorted([bad, "V0=1.0_ar=1.0_ax=1.0_L=10.0_seed=0"])     # one attempt per point
    (record,) = load_failures(out)
    assert record["key"] == bad and record["phase"] == "failed" and record["error_step"] >= 1
    assert not (out / "points" / f"{bad}.npz").exists()
    assert [r["key"] for r in load_results(out)] == ["V0=1.0_ar=1.0_ax=1.0_L=10.0_seed=0"]
    assert len(load_results(out, as_array=True)) == 1
    with pytest.warns(RuntimeWarning, match="1 state point.s. failed and are left out"):
        info = sweep.write_phase_diagram(out)
    assert info["points"] == 1 and info["failed"] == 1
    # the same command again: the failed point counts as done, nothing is run
    code, err = run_main(["sweep", path, "--out", out, "--scheduler", "local:2", "-q"], capsys)
    assert code == 0 and len(list(marks.iterdir())) == 2


@pytest.mark.slow
def test_worker_killed_mid_task_is_retried_and_continues_from_its_checkpoint(client, straight, tmp_path,
                                                                             monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    victim = config().points()[1].key
    monkeypatch.setattr(sweep_dask, "_task", functools.partial(dying_task, str(marks), victim))
    out = tmp_path / "d"
    summary = run_sweep(config(run={"checkpoint_every": 200}), out, client=client, progress=False)
    assert (marks / "died").exists() and (marks / "retried-with-checkpoint=True").exists()
    assert len(summary["computed"]) == 4 and not summary["lost"] and not summary["interrupted"]
    same_point_files(straight, out)
    assert not list((out / "checkpoints").glob("*.npz"))


@pytest.mark.slow
def test_quiet_sweep_shows_no_dask_warnings_when_a_worker_is_restarted(tmp_path, capfd, monkeypatch):
    """--quiet on a local cluster whose worker dies mid-task: the nanny restarts it and the task is
    retried, as without --quiet, but Dask's "Restarting worker" warnings are not printed."""
    pytest.importorskip("distributed", reason=NEEDS_DASK)
    import cloudpickle

    marks = tmp_path / "marks"
    marks.mkdir()
    victim = config().points()[1].key
    monkeypatch.setattr(sweep_dask, "_task", functools.partial(dying_task, str(marks), victim))
    path = tmp_path / "s.toml"
    path.write_text(toml_text(run={**RUN, "checkpoint_every": 200}))
    records = []
    handler = logging.Handler()
    handler.emit = records.append                 # what Dask's own stderr handler would print
    dask_log = logging.getLogger("distributed")
    dask_log.addHandler(handler)
    this = sys.modules[__name__]
    registered = this.__name__ in cloudpickle.cloudpickle._PICKLE_BY_VALUE_MODULES    # by the client fixture
    if not registered:
        cloudpickle.register_pickle_by_value(this)        # dying_task, sent to the cluster's workers
    try:
        code = cli.main(["sweep", str(path), "--out", str(tmp_path / "d"), "--scheduler", "local:1", "-q"])
    finally:
        if not registered:
            cloudpickle.unregister_pickle_by_value(this)
        dask_log.removeHandler(handler)
    err = capfd.readouterr().err
    assert code == 0 and (marks / "died").exists() and (marks / "retried-with-checkpoint=True").exists(), err
    shown = [f"{r.name}: {r.getMessage()}" for r in records if logging.WARNING <= r.levelno < logging.ERROR]
    assert not shown and "Restarting worker" not in err and "distributed." not in err, (shown, err)


@pytest.mark.slow
def test_a_task_that_kills_every_worker_is_reported_and_the_rest_is_stored(client, tmp_path, monkeypatch):
    victim = config().points()[-1].key
    monkeypatch.setattr(sweep_dask, "_task", functools.partial(always_dying_task, victim,
                                                               str(tmp_path / "d" / "points")))
    scheduler = client.cluster.scheduler
    old = scheduler.allowed_failures
    scheduler.allowed_failures = 0
    try:
        summary = run_sweep(config(), tmp_path / "d", client=client, progress=False)
    finally:
        scheduler.allowed_failures = old
    assert list(summary["lost"]) == [victim] and "KilledWorker" in summary["lost"][victim]
    assert len(summary["computed"]) == 3 and not summary["interrupted"]
    assert not (tmp_path / "d" / "points" / f"{victim}.json").exists()
    client.wait_for_workers(2, timeout=120)
