"""Trajectories (GSD, HOOMD schema), exact checkpoints and atomic writes."""

import errno
import subprocess
import sys
import textwrap

import gsd.hoomd
import numpy as np
import pytest

import warplane as wl
from warplane.io import (GSDWriter, atomic_write, iter_frames, load_checkpoint, read_checkpoint, read_frame, read_log,
                         read_trajectory, save_checkpoint, trajectory_length, truncate_trajectory)
from warplane.io import checkpoint as checkpoint_module


@pytest.fixture(scope="module")
def params():
    return wl.Params(L=12.0, V0=4.0, friction_ratio=1.0, init_steps=200)


def _same_state(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert np.array_equal(a[k], b[k]), k
        else:
            assert a[k] == b[k], k


# ------------------------------------------------------------------ atomic writes
def test_atomic_write_replaces_or_keeps_old(tmp_path):
    target = tmp_path / "f.txt"
    target.write_text("old")
    with atomic_write(target, "w") as fh:
        fh.write("new")
    assert target.read_text() == "new"
    with pytest.raises(OSError):
        with atomic_write(target, "w") as fh:
            fh.write("half-writ")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]  # no temporary left behind


def test_atomic_write_bytes_is_deprecated_and_still_works(tmp_path):
    from warplane.io import atomic_write_bytes

    target = tmp_path / "b.bin"
    target.write_bytes(b"old")
    with pytest.warns(DeprecationWarning, match="atomic_write_bytes is deprecated"):
        atomic_write_bytes(target, b"\x00new")
    assert target.read_bytes() == b"\x00new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.bin"]


# ------------------------------------------------------------------ checkpoints
def test_checkpoint_continues_bit_for_bit(params, tmp_path):
    n = 1500
    straight = wl.Simulation(params, seed=3)
    straight.run(2 * n)

    first = wl.Simulation(params, seed=3)
    first.run(n)
    save_checkpoint(first, tmp_path / "c.npz", extra={"note": "half way"})
    resumed = load_checkpoint(tmp_path / "c.npz")
    assert resumed.step == n and resumed.seed == 3 and resumed.params == params
    resumed.run(n)

    a, b = straight.snapshot(), resumed.snapshot()
    assert a.step == b.step == 2 * n
    for name in ("positions", "velocities", "species", "images"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    _same_state(straight.state_dict(), resumed.state_dict())
    assert straight.thermo() == resumed.thermo()
    state, extra = read_checkpoint(tmp_path / "c.npz")
    assert extra == {"note": "half way"}
    assert state["step"] == n


def test_checkpoint_carries_the_callers_arrays(params, tmp_path):
    sim = wl.Simulation(params, seed=1).run(10)
    series = np.arange(12.0).reshape(3, 4)
    save_checkpoint(sim, tmp_path / "c.npz", extra={"k": 1}, arrays={"series": series, "n": np.int64(5)})
    state, extra = read_checkpoint(tmp_path / "c.npz")
    assert extra["k"] == 1 and set(extra["arrays"]) == {"series", "n"}
    assert np.array_equal(extra["arrays"]["series"], series) and int(extra["arrays"]["n"]) == 5
    assert not any(k.startswith("extra__") for k in state)       # the state dict is unchanged
    _same_state(state, sim.state_dict())


def test_checkpoint_disk_error_keeps_previous(params, tmp_path, monkeypatch):
    sim = wl.Simulation(params, seed=1)
    sim.run(100)
    path = tmp_path / "checkpoint.npz"
    save_checkpoint(sim, path)
    good = sim.state_dict()
    sim.run(100)

    def failing_write(fh, arrays):
        fh.write(b"PK\x03\x04 partial data")  # half a zip file, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(checkpoint_module, "_write_npz", failing_write)
    with pytest.raises(OSError, match="could not write checkpoint.*previous checkpoint is left intact"):
        save_checkpoint(sim, path)
    monkeypatch.undo()
    state, _ = read_checkpoint(path)
    _same_state(good, state)
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.npz"]


def test_read_checkpoint_rejects_other_files(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a readable warplane checkpoint"):
        read_checkpoint(bad)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a warplane checkpoint"):
        read_checkpoint(tmp_path / "other.npz")
    with pytest.raises(ValueError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.npz")


# ------------------------------------------------------------------ GSD trajectories
def test_gsd_frames_follow_hoomd_schema(params, tmp_path):
    sim = wl.Simulation(params, seed=2)
    path = tmp_path / "t.gsd"
    writer = GSDWriter(path, sim, every=100)
    expected = {}

    def remember(s):
        expected[s.step] = (s.snapshot(), s.order_parameter(), s.kinetic_energy())

    sim.attach(remember, every=100)
    sim.run(400)
    writer.close()

    L = params.L
    with gsd.hoomd.open(str(path), "r") as traj:
        assert len(traj) == 4
        for frame in traj:
            step = int(frame.configuration.step)
            snap, phi, ke = expected[step]
            assert np.array_equal(frame.configuration.box, [L, L, 0, 0, 0, 0])
            assert frame.configuration.dimensions == 2
            assert list(frame.particles.types) == ["A", "B"]
            assert frame.particles.N == params.N
            pos = frame.particles.position
            assert pos.dtype == np.float32 and pos.shape == (params.N, 3)
            assert np.all(pos[:, :2] >= -L / 2) and np.all(pos[:, :2] < L / 2) and np.all(pos[:, 2] == 0)
            # HOOMD convention: file position = warplane position - L/2
            np.testing.assert_allclose(pos[:, :2] + L / 2, snap.positions, atol=1e-5 * L)
            np.testing.assert_allclose(frame.particles.velocity[:, :2], snap.velocities, rtol=1e-6, atol=1e-6)
            assert np.array_equal(frame.particles.image[:, :2], snap.images)
            # typeid 0 = "A" = s=+1, typeid 1 = "B" = s=-1
            assert np.array_equal(np.where(frame.particles.typeid == 0, 1, -1), snap.species)
            assert frame.log["warplane/order_parameter"][0] == pytest.approx(phi, abs=1e-12)
            assert frame.log["warplane/kinetic_energy"][0] == pytest.approx(ke, rel=1e-12)
            assert frame.log["warplane/time"][0] == pytest.approx(step * params.dt)
    logged = gsd.hoomd.read_log(str(path))
    assert np.array_equal(logged["configuration/step"], [100, 200, 300, 400])

    snaps = list(read_trajectory(path))
    assert [s.step for s in snaps] == [100, 200, 300, 400]
    for s in snaps:
        ref = expected[s.step][0]
        assert s.L == L and s.time == pytest.approx(ref.time)
        np.testing.assert_allclose(s.positions, ref.positions, atol=1e-5 * L)
        assert np.all(s.positions >= 0) and np.all(s.positions < L)
        assert np.array_equal(s.species, ref.species) and np.array_equal(s.images, ref.images)
        # unwrapped positions survive the shift (images consistent)
        np.testing.assert_allclose(s.unwrapped_positions(), ref.unwrapped_positions(), atol=1e-5 * L)
    log = read_log(path)
    assert np.array_equal(log["step"], [100, 200, 300, 400])
    assert log["order_parameter"][-1] == pytest.approx(expected[400][1], abs=1e-12)
    snap, last = read_frame(path)
    assert snap.step == 400 and last["step"] == 400
    pairs = list(iter_frames(path, stride=2))
    assert [(s.step, lg["step"]) for s, lg in pairs] == [(100, 100), (300, 300)]
    assert pairs[1][1]["order_parameter"] == pytest.approx(expected[300][1], abs=1e-12)


def test_gsd_box_edge_and_explicit_snapshot(params, tmp_path):
    """A particle just below x = L rounds to +L/2 in float32: it is wrapped to -L/2 with image + 1."""
    L, n = params.L, params.N
    rng = np.random.default_rng(0)
    pos = rng.uniform(0, L, size=(n, 2))
    pos[0] = [L - 1e-9, 0.5]
    species = np.repeat(np.array([1, -1], np.int8), n // 2)
    snap = wl.Snapshot(pos, rng.normal(size=(n, 2)), species, L, 1.5, 1500, np.zeros((n, 2), np.int32))
    with GSDWriter(tmp_path / "e.gsd", params) as writer:
        writer.write(snap, log={"order_parameter": 0.25})
    with gsd.hoomd.open(str(tmp_path / "e.gsd")) as traj:
        f = traj[0]
        assert np.all(f.particles.position[:, :2] < L / 2) and np.all(f.particles.position[:, :2] >= -L / 2)
        assert f.particles.image[0, 0] == 1 and f.log["warplane/order_parameter"][0] == 0.25
    back = next(read_trajectory(tmp_path / "e.gsd"))
    np.testing.assert_allclose(back.unwrapped_positions(), snap.unwrapped_positions(), atol=1e-5 * L)
    assert back.step == 1500 and back.time == 1.5
    with pytest.raises(ValueError, match="every' needs a Simulation"):
        GSDWriter(tmp_path / "x.gsd", params, every=10)


def test_truncate_trajectory(params, tmp_path):
    sim = wl.Simulation(params, seed=0)
    path = tmp_path / "t.gsd"
    with GSDWriter(path, sim, every=50):
        sim.run(300)
    assert truncate_trajectory(path, 300) == (6, 0)
    assert truncate_trajectory(path, 170) == (3, 3)
    assert [s.step for s in read_trajectory(path)] == [50, 100, 150]
    assert trajectory_length(path) == 3


def test_killed_writer_leaves_readable_file(tmp_path):
    """A process killed without closing the writer leaves every flushed frame readable."""
    path = tmp_path / "killed.gsd"
    code = textwrap.dedent(f"""
        import os, numpy as np, warplane as wl
        from warplane.io import GSDWriter
        p = wl.Params(L=10.0)
        rng = np.random.default_rng(0)
        w = GSDWriter({str(path)!r}, p)
        for k in range(3):
            snap = wl.Snapshot(rng.uniform(0, 10, (100, 2)), np.zeros((100, 2)),
                               np.repeat(np.array([1, -1]), 50), 10.0, 0.1 * k, 100 * k)
            w.write(snap)
        os._exit(9)   # no close, no interpreter shutdown
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 9, proc.stderr
    assert [s.step for s in read_trajectory(path)] == [0, 100, 200]


def test_state_holds_no_neighbour_list_and_older_states_with_one_still_continue(params):
    """The neighbour list is rebuilt on restore (it is ~20x the positions in size); states that
    carry one (written before it was dropped) continue bit for bit as well."""
    straight = wl.Simulation(params, seed=5).run(800)
    half = wl.Simulation(params, seed=5).run(400)
    state = half.state_dict()
    assert {k for k, v in state.items() if isinstance(v, np.ndarray)} == {"x", "vh", "image", "species"}
    nl = half.engine.state.nlist
    old = dict(state, nbr=nl.nbr.numpy().copy(), nbr_count=nl.count.numpy().copy(),
               x_build=nl.x_build.numpy().copy(), rebuild=int(half.engine.state.rebuild.numpy()[0]))
    for s in (state, old):
        resumed = wl.Simulation.from_state_dict(s).run(400)
        a, b = straight.snapshot(), resumed.snapshot()
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
        assert straight.thermo() == resumed.thermo()
