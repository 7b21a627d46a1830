"""CUDA path (skipped without a GPU): the graph-captured loop with device-side conditional
neighbour-list rebuilds against the host-driven loop and against the CPU."""

import numpy as np
import pytest
import warp as wp

import warplane as wl

pytestmark = pytest.mark.skipif(not wp.is_cuda_available(), reason="needs CUDA")


def start(p, seed=1):
    return wl.Simulation(p, seed=seed, device="cuda:0", precision="float64").snapshot()


def cpu_available():
    try:
        wl.Simulation(wl.Params(L=10.0, init_steps=0))
        return True
    except Exception:  # GPU machines without the CPU compiler
        return False


def test_graph_loop_equals_host_loop_bitwise():
    p = wl.Params(L=20.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    snap = start(p)
    graph = wl.Simulation.from_snapshot(p, snap, device="cuda:0", precision="float64", graph_block=100)
    host = wl.Simulation.from_snapshot(p, snap, device="cuda:0", precision="float64", graph_block=100)
    graph.run(1000)  # ten captured blocks
    host.engine._advance_host(1000)  # step by step, rebuild decided on the host
    a, b = graph.snapshot(), host.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def test_cuda_float64_equals_cpu_float64_closely():
    if not cpu_available():
        pytest.skip("no CPU kernel compiler on this machine")
    p = wl.Params(L=20.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    snap = wl.Simulation(p, seed=1).snapshot()
    cpu = wl.Simulation.from_snapshot(p, snap).run(400).snapshot()
    gpu = wl.Simulation.from_snapshot(p, snap, device="cuda:0", precision="float64").run(400).snapshot()
    np.testing.assert_allclose(gpu.positions, cpu.positions, atol=1e-9)


def test_cuda_ensemble_replica_equals_alone():
    base = wl.Params(L=20.0, V0=4.0, ax=5.0, init_steps=200)
    params = [base.replace(V0=v) for v in (2.0, 4.0, 6.0)]
    ens = wl.Ensemble(params, seeds=[0, 1, 2], device="cuda:0").run(600)
    for r in range(3):
        alone = wl.Simulation(params[r], seed=r, device="cuda:0").run(600).snapshot()
        e = ens.snapshot(r)
        assert np.array_equal(alone.positions, e.positions)


def test_cuda_ensemble_state_continues_bitwise():
    """The checkpoint path of sweeps on CUDA: an Ensemble restored from its state dict (no list
    stored, rebuilt on restore) continues the captured-graph run bit for bit."""
    base = wl.Params(L=20.0, V0=4.0, init_steps=200)
    params = [base.replace(V0=v, friction_ratio=fr) for v, fr in ((2.0, 1.0), (5.0, 0.2), (8.0, 0.5))]
    straight = wl.Ensemble(params, seeds=[0, 1, 2], device="cuda:0").run(1200)
    half = wl.Ensemble(params, seeds=[0, 1, 2], device="cuda:0").run(600)
    resumed = wl.Ensemble.from_state_dict(half.state_dict(), device="cuda:0").run(600)
    for a, b in zip(straight.snapshots(), resumed.snapshots()):
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def test_cuda_float32_energy_conservation():
    p = wl.Params(L=20.0, density=0.8, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=2.0, init_steps=0)
    sim = wl.Simulation(p, device="cuda:0", seed=2)
    e0, k0 = sim.thermo()["total_energy"], sim.kinetic_energy()
    sim.run(4000)
    assert abs(sim.thermo()["total_energy"] - e0) / k0 < 1e-3


def test_fast_particles_make_blocks_redo_with_a_test_every_step():
    """|v| = 25 moves 0.025 sigma per step > MAX_MOVE = 0.02: every graph block is flagged unsafe
    and redone with a rebuild test every step, which must give the host loop's trajectory."""
    p = wl.Params(L=20.0, density=0.5, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=25.0, init_steps=0)
    snap = start(p)
    graph = wl.Simulation.from_snapshot(p, snap, device="cuda:0", precision="float64", graph_block=100)
    host = wl.Simulation.from_snapshot(p, snap, device="cuda:0", precision="float64", graph_block=100)
    graph.run(400)
    host.engine._advance_host(400)
    assert graph.unsafe_blocks >= 1
    a, b = graph.snapshot(), host.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def test_small_skin_falls_back_to_a_test_every_step():
    """A skin too small for the margin of the unchecked steps must not use them."""
    p = wl.Params(L=20.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    snap = start(p)
    graph = wl.Simulation.from_snapshot(p, snap, device="cuda:0", precision="float64", skin=0.1, graph_block=100)
    host = wl.Simulation.from_snapshot(p, snap, device="cuda:0", precision="float64", skin=0.1, graph_block=100)
    assert graph.engine._graph_check_every() == 1
    graph.run(300)
    host.engine._advance_host(300)
    assert np.array_equal(graph.snapshot().positions, host.snapshot().positions)
