"""The replica-block step path (warplane.steppers.blocks) on the CPU, where a block is one thread: the same
trajectory as the launch-per-step loop with full rows, bit for bit; overflow, error and the choice
of the path.  Its CUDA counterparts (many threads a block, against the captured graphs) are in
tests/test_cuda.py."""

import numpy as np
import pytest
import warp as wp

import warplane as wl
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
    e.state.serial_step = False
    e.stepper.invalidate()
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
    nl = eng.state.nlist
    nl.capacity = 2
    nl.nbr = wp.zeros((2, eng.state.N), dtype=int, device="cpu")
    nl.cell_capacity = 1
    nl.cell_members = wp.zeros((nl.cell_count.shape[0], 1), dtype=int, device="cpu")
    eng.state.rebuild.fill_(1)
    ref.run(130)
    eng.run(130)
    assert nl.capacity > 2 and nl.cell_capacity > 1
    assert nl.nbr.shape[0] == nl.capacity and nl.cell_members.shape[1] == nl.cell_capacity
    assert same(ref, eng)


def test_blocks_report_a_nan_at_its_exact_step_and_stop():
    """A chunk that goes bad is run again a step at a time from its start: the error names the exact
    step, and the engine is left at that step (its step count and state agree, as the host loop's)."""
    _, eng = engines()
    x = eng.state.x[eng.state.parity].numpy()
    x[5, 1] = np.nan
    eng.state.x[eng.state.parity].assign(x)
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
        x = eng.state.x[eng.state.parity].numpy()
        x[1] = (x[0] + np.array([0.3, 0.0])) % p.L
        eng.state.x[eng.state.parity].assign(x)
        eng.state.rebuild.fill_(1)
        with pytest.raises(wl.SimulationError, match="blew up") as err:
            eng.run(100)
        runs[path] = (err.value.step, eng.step, str(err.value).split(":")[0])
    assert runs["graph"] == runs["blocks"]
    assert 10 < runs["blocks"][0] < 74 and "at step" in runs["blocks"][2]


def test_the_plan_takes_the_blocks_for_small_replicas_and_the_graphs_for_large_ones():
    """plan_for on an H100's figures (132 multiprocessors, sm_90), no GPU needed: the replica blocks
    while a replica is at most BLOCKS_UP_TO[its cluster] particles, the graphs beyond; the CPU's host
    loop; an explicit path wins; the blocks need the cells builder."""
    from warplane.plan import BLOCKS_UP_TO, SORT_EVERY, SORT_FROM, Plan, plan_for

    h100 = dict(device="cuda:0", sm_count=132, arch=90)
    one = plan_for(6400, 1, **h100)
    assert one == Plan("blocks", block_dim=416, cluster=16, registers=64)
    assert plan_for(6400, 64, **h100).cluster == 2 and plan_for(6400, 64, **h100).block_dim == 800
    assert plan_for(BLOCKS_UP_TO[16], 1, **h100).path == "blocks"
    assert plan_for(BLOCKS_UP_TO[16] + 1, 1, **h100).path == "graph"
    assert plan_for(25600, 8, **h100).path == "blocks" and plan_for(102400, 8, **h100).path == "graph"
    assert plan_for(102400, 64, **h100).path == "blocks" and plan_for(409600, 32, **h100).path == "graph"
    assert plan_for(1638400, 1, **h100) == Plan("graph", sort_every=SORT_EVERY)
    # the graph path sorts from SORT_FROM particles a replica on; the blocks and the host loop never
    assert plan_for(SORT_FROM, 1, **h100).sort_every == SORT_EVERY
    assert plan_for(SORT_FROM - 2, 1, **h100, step_path="graph").sort_every == 0
    assert plan_for(1638400, 1, **h100, step_path="blocks").sort_every == 0
    assert plan_for(1638400, 1, "cpu").sort_every == 0
    assert plan_for(6400, 1, **h100, builder="hashgrid").path == "graph"
    assert plan_for(6400, 1, **h100, step_path="graph").path == "graph"
    assert plan_for(1638400, 1, **h100, step_path="blocks").path == "blocks"
    assert plan_for(6400, 1, "cpu") == Plan("host") and plan_for(6400, 64, "cpu").path == "host"
    assert plan_for(6400, 1, "cpu", step_path="blocks").path == "blocks"
    # graph_block: steps a graph, and a launch where given (whole rebuild-test periods)
    assert plan_for(6400, 1, **h100).launch_steps == 5000
    assert plan_for(6400, 1, **h100, graph_block=98) == one.replace(graph_block=100, launch_steps=100)
    assert plan_for(6400, 1, arch=80, sm_count=108, device="cuda:0").cluster == 1  # no clusters before sm_90
    with pytest.raises(ValueError, match="step_path must be one of"):
        plan_for(6400, 1, **h100, step_path="fastest")
    with pytest.raises(ValueError, match="needs neighbor_builder = 'cells'"):
        plan_for(6400, 1, **h100, step_path="blocks", builder="hashgrid")


def test_the_plan_picks_the_measured_fastest_path_at_each_size_of_the_stored_measurements():
    """Checks plan_for against the stored H100 and H200 timings (the rows of case "plan" in
    benchmarks/results.csv, from a flowing state): at every tabulated (N, replicas) the path "auto"
    plans is within 5 % of the fastest path measured there (the spatial sort, which changes the sums'
    order, is not a path)."""
    import csv
    from pathlib import Path

    from warplane.plan import plan_for

    with open(Path(__file__).parents[1] / "benchmarks" / "results.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["case"] == "plan"]
    assert {r["device"] for r in rows} == {"NVIDIA H100 80GB HBM3", "NVIDIA H200"}
    times: dict = {}
    for r in rows:  # both cards have 132 multiprocessors of sm_90
        if r["path"] in ("graph", "blocks") and not r["variant"].startswith("sort_every"):
            times.setdefault((r["device"], int(r["N"]), int(r["replicas"])), {})[r["path"]] = float(r["value"])
    assert len(times) >= 24
    for (device, n, R), t in times.items():
        path = plan_for(n, R, "cuda:0", sm_count=132, arch=90).path
        assert t[path] <= 1.05 * min(t.values()), (device, n, R, path, t)


def test_a_plan_is_validated_and_an_explicit_one_is_kept():
    from warplane.plan import Plan

    for bad, match in ((dict(path="gpu"), "Plan.path must be one of"),
                       (dict(path="blocks", block_dim=100), "multiple of 32"),
                       (dict(path="blocks", cluster=3), "power of two"),
                       (dict(path="graph", graph_block=1), "graph_block must be a whole number >= 2"),
                       (dict(path="blocks", launch_steps=0), "launch_steps must be a whole number >= 1")):
        with pytest.raises(ValueError, match=match):
            Plan(**bad)
    p = BASE.replace(init_steps=0)
    e = Engine.initial([p], [0], device="cpu", step_path=Plan("blocks", launch_steps=300))
    assert e.plan == Plan("blocks", launch_steps=300) and e.stepper.path == "blocks"
    with pytest.raises(ValueError, match="path 'graph' needs a CUDA device"):
        Engine.initial([p], [0], device="cpu", step_path=Plan("graph"))
    with pytest.raises(ValueError, match="step_path must be one of"):
        wl.Simulation(p, step_path="fast")
    with pytest.raises(ValueError, match="needs neighbor_builder = 'cells'"):
        wl.Simulation(p, step_path="blocks", neighbor_builder="hashgrid")


def test_cluster_size_fills_the_multiprocessors():
    from warplane.plan import MAX_CLUSTER, MAX_NONPORTABLE_CLUSTER, NONPORTABLE_REPLICAS, cluster_size

    assert cluster_size(1, 132, 90) == cluster_size(2, 132, 90) == MAX_NONPORTABLE_CLUSTER == 16
    assert NONPORTABLE_REPLICAS == 4
    assert cluster_size(1, 132, 90, nonportable=False) == MAX_CLUSTER == 8   # a device without them
    assert cluster_size(4, 132, 90) == 16 and cluster_size(5, 132, 90) == 8  # up to NONPORTABLE_REPLICAS
    assert cluster_size(2, 16, 90) == 8                                      # fewer multiprocessors
    assert cluster_size(16, 132, 90) == 8 and cluster_size(32, 132, 90) == 4 and cluster_size(64, 132, 90) == 2
    assert cluster_size(66, 132, 90) == 2 and cluster_size(67, 132, 90) == 1 and cluster_size(256, 132, 90) == 1
    assert cluster_size(1, 132, 80) == 1          # no clusters before sm_90


def test_block_registers_by_blocks_a_multiprocessor():
    from warplane.plan import block_registers

    # 64 registers where each multiprocessor gets at most one block of the launch
    assert block_registers(128, 132, 1024) == 64 and block_registers(132, 132, 1024) == 64
    # two blocks a multiprocessor where there are more blocks
    assert block_registers(256, 132, 1024) == 32 and block_registers(133, 132, 1024) == 32
    assert block_registers(64, 132, 512) == 64 and block_registers(256, 132, 512) == 64
    assert block_registers(64, 132, 2048) == 32
    assert block_registers(0, 0, 1024) == 0   # nothing known of the launch
    from warplane import kernels as K

    with pytest.raises(ValueError, match=r"regs must be in 1\.\.64 for 1024 threads a block"):
        K.get_block_kernel(K.get_kernels(wp.float32, "wca"), 1024, regs=80)


def test_block_size_spreads_the_particles_over_full_rounds():
    """The threads of a replica's block: as few rounds of particles a thread as MAX_BLOCK_DIM allows, the
    block just large enough for them (a multiple of the warp), so no round is left to a few warps."""
    import math
    import warplane.plan as B

    assert B.MAX_BLOCK_DIM == 1024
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
    assert sim.engine.plan.path == "blocks"
    sim.run(20)
    assert sim.step == 20 and np.isfinite(sim.snapshot().positions).all()
    assert wl.Simulation.from_snapshot(p, snap).engine.plan.path == "host"   # the CPU's own loop
    with pytest.raises(ValueError, match="step_path"):
        wl.Simulation.from_snapshot(p, snap, step_path="fastest")


def test_a_launch_runs_launch_steps_unless_graph_block_is_given_and_a_state_keeps_the_choice(monkeypatch):
    from warplane.plan import LAUNCH_STEPS, Plan
    from warplane.steppers.blocks import ReplicaBlocks

    p = BASE.replace(init_steps=0)
    seen = []
    real = ReplicaBlocks._launch
    monkeypatch.setattr(ReplicaBlocks, "_launch", lambda self, n: (seen.append(n), real(self, n)))
    e = Engine.initial([p], [0], device="cpu", step_path=Plan("blocks", launch_steps=400))
    e.run(2 * 400 + 36)
    assert seen == [400, 400, 36]
    # a given graph_block is the launch's length too; a state written with the default resumes with it
    seen.clear()
    g = Engine.initial([p], [0], device="cpu", step_path="blocks", graph_block=64)
    g.run(150)
    assert seen == [64, 64, 22]
    d = Engine.initial([p], [0], device="cpu", step_path="blocks")
    assert d.plan.launch_steps == LAUNCH_STEPS == 5000
    assert Engine.from_state_dict(d.state_dict(), step_path="blocks").plan.launch_steps == LAUNCH_STEPS
    assert Engine.from_state_dict(g.state_dict(), step_path="blocks").plan.launch_steps == 64
    assert d.state_dict()["graph_block"] == 200 and g.state_dict()["graph_block"] == 64  # the stored format
