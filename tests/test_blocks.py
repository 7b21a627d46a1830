"""The replica-block step path (warplane.blocks) on the CPU, where a block is one thread: the same
trajectory as the launch-per-step loop with full rows, bit for bit; overflow, error and the choice
of the path.  Its CUDA counterparts (many threads a block, against the captured graphs) are in
tests/test_cuda.py."""

import numpy as np
import pytest
import warp as wp

import warplane as wl
from warplane.blocks import MIN_REPLICAS, choose_step_path
from warplane.engine import Engine

BASE = wl.Params(L=16.0, V0=4.0, ax=5.0, init_steps=100)
POINTS = ((2.0, 1.0), (5.0, 0.2), (9.0, 0.5))


def engines(**kw):
    params = [BASE.replace(V0=v, friction_ratio=fr) for v, fr in POINTS]
    out = []
    for path in ("graph", "blocks"):
        e = Engine.initial(params, [0, 1, 2], device="cpu", neighbor_builder="cells", step_path=path,
                           graph_block=64, **kw)
        out.append(e)
    return out


def full_rows(e):
    """The CPU loop with full rows (the CUDA step's sum), not the CPU's pair-once evaluation."""
    e._serial_step = False
    e._graphs.clear()
    return e


def same(a, b):
    return all(np.array_equal(x.positions, y.positions) and np.array_equal(x.velocities, y.velocities)
               and np.array_equal(x.images, y.images) for x, y in zip(a.snapshots(), b.snapshots()))


def test_blocks_equal_the_step_loop_bitwise():
    """Protocol and 301 steps (chunks of 64 and an odd rest): every replica's state equals the
    launch-per-step loop's, bit for bit, though the block path rebuilds each replica's list on its
    own schedule inside the kernel."""
    host, blocks = engines()
    # the initial protocol ran with each engine's own CPU step (pair-once on the host loop), so
    # compare from one state: restart both from the host engine's snapshots
    snaps = host.snapshots()
    params = host.params
    host = full_rows(Engine.from_snapshots(params, snaps, [0, 1, 2], device="cpu", neighbor_builder="cells",
                                           step_path="graph", graph_block=64))
    blocks = Engine.from_snapshots(params, snaps, [0, 1, 2], device="cpu", neighbor_builder="cells",
                                   step_path="blocks", graph_block=64)
    host.run(301)
    blocks.run(301)
    assert host.step == blocks.step == 301
    assert same(host, blocks)
    moved = blocks.snapshots()[2].positions - snaps[2].positions
    moved -= BASE.L * np.round(moved / BASE.L)
    assert np.abs(moved).max() > 0.5 * blocks.skin  # the lists had to be rebuilt inside the kernel
    # thermo read-outs go through the same arrays: equal too
    assert np.array_equal(host.potential_energies(), blocks.potential_energies())


def test_blocks_grow_overflowing_rows_and_cells_and_redo_the_chunk():
    host, blocks = engines()
    snaps = host.snapshots()
    ref = full_rows(Engine.from_snapshots(host.params, snaps, [0, 1, 2], device="cpu", neighbor_builder="cells",
                                          step_path="graph"))
    eng = Engine.from_snapshots(host.params, snaps, [0, 1, 2], device="cpu", neighbor_builder="cells",
                                step_path="blocks", graph_block=64)
    nl = eng._nlist
    nl.capacity = 2
    nl.nbr = wp.zeros((2, eng._N), dtype=int, device="cpu")
    nl.cell_capacity = 1
    nl.cell_members = wp.zeros((nl.cell_count.shape[0], 1), dtype=int, device="cpu")
    eng._rebuild.fill_(1)
    ref.run(130)
    eng.run(130)
    assert nl.capacity > 2 and nl.cell_capacity > 1
    assert nl.nbr.shape[0] == nl.capacity and nl.cell_members.shape[1] == nl.cell_capacity
    assert same(ref, eng)


def test_blocks_report_a_nan_at_its_exact_step_and_stop():
    """A chunk that goes bad is run again a step at a time from its start: the error names the exact
    step, and the engine is left at that step (its step count and state agree, as the host loop's)."""
    _, eng = engines()
    x = eng._x[eng._parity].numpy()
    x[5, 1] = np.nan
    eng._x[eng._parity].assign(x)
    with pytest.raises(wl.SimulationError, match=r"went bad at step 1 .*NaN") as err:
        eng.run(200)
    assert err.value.step == 1 and eng.step == 1


def test_blocks_report_a_blow_up_mid_chunk_at_the_host_loops_step():
    """Two particles pushed 0.3 sigma apart in the middle of a run blow apart: the block path reports
    the exact step, the same as the CPU's host loop on the same state, with the same state left."""
    p = wl.Params(L=12.0, V0=2.0, ax=1.0, init_steps=0)
    runs = {}
    for path in ("graph", "blocks"):
        eng = Engine.initial([p], [3], device="cpu", step_path=path, graph_block=64)
        eng.run(10)
        x = eng._x[eng._parity].numpy()
        x[1] = (x[0] + np.array([0.3, 0.0])) % p.L
        eng._x[eng._parity].assign(x)
        eng._rebuild.fill_(1)
        with pytest.raises(wl.SimulationError, match="blew up") as err:
            eng.run(100)
        runs[path] = (err.value.step, eng.step, str(err.value).split(":")[0])
    assert runs["graph"] == runs["blocks"]
    assert 10 < runs["blocks"][0] < 74 and "at step" in runs["blocks"][2]


def test_step_path_choice_and_bad_values(monkeypatch):
    import warplane.blocks

    monkeypatch.delenv("WARPLANE_STEP_PATH", raising=False)
    assert MIN_REPLICAS == 1  # the blocks win from one replica on (docs/performance.md, 2026-12-24)
    assert choose_step_path("auto", "cuda:0", 8, "cells") == "blocks"
    assert choose_step_path("auto", "cuda:0", 1, "cells") == "blocks"
    assert choose_step_path("auto", "cuda:0", 1, "hashgrid") == "graph"
    monkeypatch.setattr(warplane.blocks, "MIN_REPLICAS", None)  # None: "auto" never takes the blocks
    assert choose_step_path("auto", "cuda:0", 1024, "cells") == "graph"
    monkeypatch.setattr(warplane.blocks, "MIN_REPLICAS", 16)
    MIN = 16
    assert choose_step_path("auto", "cuda:0", MIN, "cells") == "blocks"
    assert choose_step_path("auto", "cuda:0", MIN - 1, "cells") == "graph"
    assert choose_step_path("auto", "cuda:0", MIN, "hashgrid") == "graph"
    assert choose_step_path("auto", "cpu", 10 * MIN, "cells") == "graph"
    assert choose_step_path("blocks", "cpu", 1, "cells") == "blocks"
    monkeypatch.setenv("WARPLANE_STEP_PATH", "graph")
    assert choose_step_path("auto", "cuda:0", MIN, "cells") == "graph"
    assert choose_step_path("blocks", "cuda:0", MIN, "cells") == "blocks"  # an explicit path wins
    monkeypatch.setenv("WARPLANE_STEP_PATH", "fastest")
    with pytest.raises(ValueError, match="WARPLANE_STEP_PATH must be one of"):
        choose_step_path("auto", "cuda:0", 1, "cells")
    monkeypatch.delenv("WARPLANE_STEP_PATH")
    with pytest.raises(ValueError, match="step_path must be one of"):
        wl.Simulation(BASE.replace(init_steps=0), step_path="fast")
    with pytest.raises(ValueError, match="needs neighbor_builder = 'cells'"):
        wl.Simulation(BASE.replace(init_steps=0), step_path="blocks", neighbor_builder="hashgrid")
    # WARPLANE_MIN_REPLICAS: another threshold for "auto", without editing the code
    monkeypatch.setenv("WARPLANE_MIN_REPLICAS", "1")
    assert choose_step_path("auto", "cuda:0", 1, "cells") == "blocks"
    assert choose_step_path("auto", "cuda:0", 1, "hashgrid") == "graph"   # the blocks need the cells
    assert choose_step_path("auto", "cpu", 4, "cells") == "graph"
    assert choose_step_path("graph", "cuda:0", 4, "cells") == "graph"      # an explicit path wins
    for bad in ("0", "-2", "many", "1.5"):
        monkeypatch.setenv("WARPLANE_MIN_REPLICAS", bad)
        with pytest.raises(ValueError, match="WARPLANE_MIN_REPLICAS must be a whole number >= 1"):
            choose_step_path("auto", "cuda:0", 1, "cells")


def test_cluster_size_fills_the_multiprocessors_and_the_environment_overrides(monkeypatch):
    from warplane.blocks import MAX_CLUSTER, MAX_NONPORTABLE_CLUSTER, NONPORTABLE_REPLICAS, _env_cluster, cluster_size

    assert cluster_size(1, 132, 90) == cluster_size(2, 132, 90) == MAX_NONPORTABLE_CLUSTER == 16
    assert NONPORTABLE_REPLICAS == 4
    assert cluster_size(1, 132, 90, nonportable=False) == MAX_CLUSTER == 8   # a device without them
    assert cluster_size(4, 132, 90) == 16 and cluster_size(5, 132, 90) == 8  # up to NONPORTABLE_REPLICAS
    assert cluster_size(2, 16, 90) == 8                                      # fewer multiprocessors
    assert cluster_size(16, 132, 90) == 8 and cluster_size(32, 132, 90) == 4 and cluster_size(64, 132, 90) == 2
    assert cluster_size(66, 132, 90) == 2 and cluster_size(67, 132, 90) == 1 and cluster_size(256, 132, 90) == 1
    assert cluster_size(1, 132, 80) == 1          # no clusters before sm_90
    assert _env_cluster() == 0
    monkeypatch.setenv("WARPLANE_BLOCK_CLUSTER", "2")
    assert _env_cluster() == 2
    monkeypatch.setenv("WARPLANE_BLOCK_CLUSTER", "16")  # a non-portable size of sm_90
    assert _env_cluster() == 16
    for bad in ("3", "32"):
        monkeypatch.setenv("WARPLANE_BLOCK_CLUSTER", bad)
        with pytest.raises(ValueError, match="WARPLANE_BLOCK_CLUSTER must be a power of two <= 16"):
            _env_cluster()


def test_block_registers_default_and_environment(monkeypatch):
    import warplane.blocks as B
    from warplane import kernels as K
    import warp as wp

    monkeypatch.delenv("WARPLANE_BLOCK_REGS", raising=False)
    assert B.REGS is None
    # 64 registers where each multiprocessor gets at most one block of the launch, else the compiler's
    assert B.block_registers(128, 132) == 64 and B.block_registers(132, 132, 1024) == 64
    # two blocks a multiprocessor where there are more blocks
    assert B.block_registers(256, 132) == 32 and B.block_registers(133, 132) == 32
    assert B.block_registers(64, 132, 512) == 64 and B.block_registers(256, 132, 512) == 64
    assert B.block_registers(64, 132, 2048) == 32
    assert B.block_registers() == 0   # nothing known of the launch
    monkeypatch.setattr(B, "REGS", 48)
    assert B.block_registers(128, 132) == 48
    monkeypatch.setattr(B, "REGS", None)
    monkeypatch.setenv("WARPLANE_BLOCK_REGS", "64")
    assert B.block_registers() == 64 and B.block_registers(256, 132) == 64
    monkeypatch.setenv("WARPLANE_BLOCK_REGS", "0")
    assert B.block_registers(128, 132) == 0
    monkeypatch.setenv("WARPLANE_BLOCK_REGS", "many")
    with pytest.raises(ValueError, match="WARPLANE_BLOCK_REGS must be a number of registers"):
        B.block_registers()
    with pytest.raises(ValueError, match=r"regs must be in 1\.\.64 for 1024 threads a block"):
        K.get_block_kernel(K.get_kernels(wp.float32, "wca"), 1024, regs=80)


def test_block_size_spreads_the_particles_over_full_rounds():
    """The threads of a replica's block: as few rounds of particles a thread as MAX_BLOCK_DIM allows, the
    block just large enough for them (a multiple of the warp), so no round is left to a few warps."""
    import math
    import warplane.blocks as B

    assert B.BLOCK_DIM is None and B.MAX_BLOCK_DIM == 1024
    assert B.block_size(6400, 2) == 800    # 4 full rounds (1024 threads: 3 rounds and 256 particles)
    assert B.block_size(6400, 8) == 800    # one system on 8 blocks: one round, 6400 threads
    assert B.block_size(6400, 1) == 928    # 7 rounds of 928 (6496 slots) against 7 of 1024 (7168)
    assert B.block_size(100, 1) == 128 and B.block_size(2048, 2) == 1024 and B.block_size(2049, 2) == 544
    for n in (1, 31, 500, 1000, 4097, 6400, 14400, 25600):
        for c in (1, 2, 4, 8):
            bd = B.block_size(n, c)
            rounds = math.ceil(n / (c * B.MAX_BLOCK_DIM))
            assert bd % 32 == 0 and 32 <= bd <= B.MAX_BLOCK_DIM
            assert math.ceil(n / (c * bd)) == rounds      # no more rounds than with the largest blocks
            assert c * (bd - 32) * rounds < n              # and no block a warp larger than those need
    # register budgets come in steps of 8 (800 threads: 64; two blocks of 928 a multiprocessor: 32)
    assert B.block_registers(128, 132, 800) == 64 and B.block_registers(256, 132, 928) == 32
    assert B.block_registers(256, 132, 800) == 40


def test_blocks_with_spatial_sorting_equal_the_step_loop_with_it():
    """Sorting every 50 steps permutes the particles and forces a rebuild, which the block path takes
    as every replica's request: the same trajectory as the step loop sorting at the same steps."""
    host, _ = engines()
    snaps, params = host.snapshots(), host.params
    kw = dict(device="cpu", neighbor_builder="cells", graph_block=64, sort_every=50)
    a = full_rows(Engine.from_snapshots(params, snaps, [0, 1, 2], step_path="graph", **kw))
    b = Engine.from_snapshots(params, snaps, [0, 1, 2], step_path="blocks", **kw)
    a.run(170)
    b.run(170)
    assert a._order.sorts == b._order.sorts > 0
    assert same(a, b)


def test_simulation_from_snapshot_takes_a_step_path():
    """Simulation.from_snapshot passes step_path on like the constructor (the CUDA tests pin the graph
    path with it); a bad value names the parameter and the choices."""
    p = wl.Params(L=12.0, init_steps=0)
    snap = wl.Simulation(p, seed=1).snapshot()
    sim = wl.Simulation.from_snapshot(p, snap, step_path="blocks")
    assert sim.engine._step_path == "blocks"
    sim.run(20)
    assert sim.step == 20 and np.isfinite(sim.snapshot().positions).all()
    assert wl.Simulation.from_snapshot(p, snap).engine._step_path == "graph"   # the CPU's own loop
    with pytest.raises(ValueError, match="step_path"):
        wl.Simulation.from_snapshot(p, snap, step_path="fastest")


def test_a_launch_runs_launch_steps_unless_graph_block_is_given_and_a_state_keeps_the_choice(monkeypatch):
    import warplane.blocks as B

    p = BASE.replace(init_steps=0)
    seen = []
    real = Engine._launch_blocks
    monkeypatch.setattr(Engine, "_launch_blocks", lambda self, n: (seen.append(n), real(self, n)))
    monkeypatch.setattr(B, "LAUNCH_STEPS", 400)  # (5000 by default: a shorter run here)
    e = Engine.initial([p], [0], device="cpu", step_path="blocks")
    e.run(2 * B.LAUNCH_STEPS + 36)
    assert seen == [B.LAUNCH_STEPS, B.LAUNCH_STEPS, 36]
    seen.clear()
    monkeypatch.setenv("WARPLANE_BLOCK_STEPS", "300")
    e.run(700)
    assert seen == [300, 300, 100]
    for bad in ("1", "x"):
        monkeypatch.setenv("WARPLANE_BLOCK_STEPS", bad)
        with pytest.raises(ValueError, match="WARPLANE_BLOCK_STEPS must be a whole number >= 2"):
            B.launch_steps()
    monkeypatch.delenv("WARPLANE_BLOCK_STEPS")
    # a given graph_block is the launch's length too; a state written with the default resumes with it
    seen.clear()
    g = Engine.initial([p], [0], device="cpu", step_path="blocks", graph_block=64)
    g.run(150)
    assert seen == [64, 64, 22]
    assert Engine.from_state_dict(e.state_dict())._launch_steps is None
    assert Engine.from_state_dict(g.state_dict())._launch_steps == 64
    assert e.state_dict()["graph_block"] == 200 and g.state_dict()["graph_block"] == 64  # the stored format
