"""CUDA path (skipped without a GPU).  Nothing here needs Warp's CPU kernel compiler, which the GPU
machines lack: references are numpy (forces, energy), a stored CPU float64 trajectory
(tests/data/cpu_float64_reference.npz, written by tests/data/make_cuda_reference.py), or other CUDA
runs (graph loop against host loop, replicas against single systems).

Run on a GPU machine with ``python -m pytest tests/test_cuda.py -q``."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import warp as wp

import warplane as wl
from warplane.engine import Engine

from device_checks import reciprocal_mismatches
from reference import cutoff_of, fast_lanes, largest_neighbour_count, random_gas, reference_forces, snapshot_of

pytestmark = pytest.mark.skipif(not wp.is_cuda_available(), reason="needs CUDA")

DATA = Path(__file__).parent / "data"
DEV = "cuda:0"


def start(p, seed=1):
    return wl.Simulation(p, seed=seed, device=DEV, precision="float64").snapshot()


def stored_reference():
    with np.load(DATA / "cpu_float64_reference.npz") as z:
        ref = {k: z[k] for k in z.files}
    p = wl.Params.from_dict(json.loads(str(ref["params"])))
    snap = wl.Snapshot(ref["positions0"], ref["velocities0"], ref["species"], p.L)
    return p, snap, ref


def same_state(a, b):
    return np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


# ------------------------------------------------------------------ forces and energy against numpy
@pytest.mark.parametrize("potential", ["wca", "lj"])
@pytest.mark.parametrize("builder", ["cells", "hashgrid"])
@pytest.mark.parametrize("units", [(1.0, 1.0), (1.3, 0.7)], ids=["sigma1-eps1", "sigma1.3-eps0.7"])
def test_cuda_forces_and_energy_match_all_pairs_reference(potential, builder, units):
    """The same configurations as test_core's CPU check (pairs across the boundary, right at the
    cut-off), on cuda:0, float64 and float32, against the O(N^2) numpy sum."""
    sigma, eps = units
    rng = np.random.default_rng(3)
    L = 12.0 * sigma
    rc = cutoff_of(potential, sigma)  # the table's
    fixed = np.array([[0.05, 5.0], [12.0 - 0.9, 5.0], [6.0, 0.1], [6.0, 12.0 - 0.95]]) * sigma
    fixed = np.concatenate([fixed, [[3.0 * sigma, 3.0 * sigma], [3.0 * sigma + rc - 1e-7, 3.0 * sigma],
                                    [9.0 * sigma, 9.0 * sigma], [9.0 * sigma + rc + 1e-7, 9.0 * sigma]]])
    pos = random_gas(80, L, rng, rmin=(0.85 if potential == "wca" else 0.9) * sigma, fixed=fixed)
    p = wl.Params(L=L, density=len(pos) / L ** 2, potential=potential, sigma=sigma, epsilon=eps, mass=2.0)
    f_ref, e_ref = reference_forces(pos, L, potential, eps=eps, sigma=sigma)
    scale = np.abs(f_ref).max()
    assert scale > 1.0
    sim = wl.Simulation.from_snapshot(p, snapshot_of(pos, L), device=DEV, precision="float64",
                                      neighbor_builder=builder)
    # float64: the same arithmetic as the CPU up to fused multiply-adds (a few rounding units)
    np.testing.assert_allclose(sim.forces(), f_ref, rtol=1e-10, atol=1e-10 * scale)
    assert sim.potential_energy() == pytest.approx(e_ref, rel=1e-11, abs=1e-11)
    assert np.abs(sim.forces().sum(axis=0)).max() < 1e-9 * scale
    # float32: rounding 6e-8 relative on coordinates, amplified ~13x by the r^-13 force law near contact
    # and summed over <~ 10 neighbours: < 1e-4 of the largest force; the energy likewise.  Without the
    # pairs 1e-7 from the cut-off (float32 cannot tell 1e-7 at r ~ 3: its spacing there is 2.4e-7)
    pos32 = random_gas(80, L, np.random.default_rng(4), rmin=(0.85 if potential == "wca" else 0.9) * sigma,
                       fixed=fixed[:4])
    f32_ref, e32_ref = reference_forces(pos32, L, potential, eps=eps, sigma=sigma)
    scale32 = np.abs(f32_ref).max()
    sim32 = wl.Simulation.from_snapshot(p, snapshot_of(pos32, L), device=DEV, precision="float32",
                                        neighbor_builder=builder)
    np.testing.assert_allclose(sim32.forces(), f32_ref, rtol=0, atol=1e-4 * scale32)
    assert sim32.potential_energy() == pytest.approx(e32_ref, rel=1e-4, abs=1e-4)


# ------------------------------------------------------------------ CUDA float64 against the stored CPU run
def test_cuda_float64_trajectory_matches_stored_cpu_reference():
    """From the stored start state, cuda:0 float64 must follow the CPU float64 trajectory stored beside
    this file.  The two differ only by rounding (CUDA contracts a*b + c into fused multiply-adds):
    about one rounding unit (~1e-15 on coordinates of order 1-10) per step.  The file holds how far a
    1e-15 displacement of the start grows over the run (kick_dx, kick_dv); STEPS such kicks, one per
    step, with a factor 100 for their size and for the velocity and force rounding, bound the
    difference (~1e-8 in x, ~1e-7 in v).  A wrong force or friction term moves the end state far more:
    changing epsilon or a_x by 1e-6 relative moves the positions by 3e-6 (measured on the CPU)."""
    p, snap, ref = stored_reference()
    steps = int(ref["steps"])
    tol_x = 100 * steps * float(ref["kick_dx"])
    tol_v = 100 * steps * float(ref["kick_dv"])
    assert tol_x < 1e-7 and tol_v < 1e-6  # the run is short enough for a meaningful comparison
    gpu = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64").run(steps).snapshot()
    d = gpu.positions - ref["positions"]
    d -= p.L * np.round(d / p.L)
    assert np.abs(d).max() < tol_x, (np.abs(d).max(), tol_x)
    assert np.abs(gpu.velocities - ref["velocities"]).max() < tol_v, (np.abs(gpu.velocities - ref["velocities"]).max(), tol_v)
    assert np.array_equal(gpu.images, ref["images"])
    moved = ref["positions"] - ref["positions0"]
    moved -= p.L * np.round(moved / p.L)
    assert np.abs(moved).max() > 1e5 * tol_x  # the particles did move: the comparison is not vacuous


def test_graph_loop_equals_host_loop_bitwise():
    p = wl.Params(L=20.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    snap = start(p)
    graph = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    host = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    graph.run(1000)  # ten captured blocks
    host.engine.stepper.host.advance(1000)  # step by step, rebuild decided on the host
    assert same_state(graph.snapshot(), host.snapshot())


# ------------------------------------------------------------------ overflow -> grow -> redo in a captured graph
def _shrink_list(sim, capacity):
    nl = sim.engine.state.nlist
    nl.capacity = capacity
    nl.nbr = wp.zeros((capacity, sim.engine.state.N), dtype=int, device=sim.device)
    sim.engine.stepper.invalidate()
    sim.engine.state.rebuild.fill_(1)  # the first conditional node of the next block rebuilds (and overflows)


def test_list_overflow_at_the_first_graph_rebuild_grows_and_redoes_the_block():
    """Capacity 2 (real rows hold up to ~10): the rebuild in the first conditional node of the block
    overflows, the block runs on truncated rows (and blows up within ~50 steps: positions then run far
    out of the box, which the cell build must survive), is redone after the list grew, and the run
    equals one that never overflowed, bit for bit."""
    p, snap, _ = stored_reference()
    ref = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100).run(400)
    sim = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    most = largest_neighbour_count(snap.positions, p.L, sim.engine.state.nlist.r_list)
    assert most > 2
    _shrink_list(sim, 2)
    sim.run(400)  # four captured blocks
    # the blown-up block also moved particles farther than MAX_MOVE per step, so after the list grew it
    # is redone as a graph with a test every step; the blocks after it run as graphs too
    assert sim.unsafe_blocks <= 1
    assert sim.engine.state.nlist.capacity >= most
    assert sim.engine.state.nlist.nbr.shape[0] == sim.engine.state.nlist.capacity
    assert sim.step == 400
    assert same_state(sim.snapshot(), ref.snapshot())


def test_list_overflow_at_a_later_graph_rebuild_grows_and_redoes_the_block():
    """Capacity exactly the largest row at the start: the first builds fit, a later conditional
    rebuild inside a block overflows as the rows fluctuate (on the CPU the largest row exceeds the
    start's by step ~200), and the block is redone with a larger list."""
    p, snap, _ = stored_reference()
    ref = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100).run(1200)
    sim = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    most = largest_neighbour_count(snap.positions, p.L, sim.engine.state.nlist.r_list)
    _shrink_list(sim, most)
    host_builds = sim.engine.state.nlist.builds
    sim.run(1200)
    assert sim.engine.state.nlist.builds == host_builds and sim.unsafe_blocks == 0  # grown and redone as graphs only
    assert sim.engine.state.nlist.capacity > most               # it did overflow, later than the first build
    assert same_state(sim.snapshot(), ref.snapshot())


def test_cell_overflow_in_a_graph_rebuild_grows_and_redoes_the_block():
    """Cells of the cell-list builder hold up to 4 particles here; capacity 1 overflows in the graph's
    first conditional rebuild (rows then miss neighbours); the block is redone after the cells grew."""
    p, snap, _ = stored_reference()
    ref = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100).run(400)
    sim = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    nl = sim.engine.state.nlist
    assert nl.builder == "cells"
    cell = np.minimum((snap.positions / nl.cell_width).astype(int), nl.dims - 1)
    fullest = int(np.bincount(cell[:, 1] * nl.dims + cell[:, 0]).max())   # 4 at the start
    assert fullest >= 2
    nl.cell_capacity = 1
    nl.cell_members = wp.zeros((nl.cell_count.shape[0], 1), dtype=int, device=sim.device)
    sim.engine.stepper.invalidate()
    sim.engine.state.rebuild.fill_(1)
    sim.run(400)
    assert sim.unsafe_blocks <= 1      # the blown-up block, redone with a test every step (see above)
    assert nl.cell_capacity >= fullest and nl.cell_members.shape[1] == nl.cell_capacity
    assert same_state(sim.snapshot(), ref.snapshot())


def test_fast_particles_make_blocks_redo_with_a_test_every_step():
    """|v| = 25 moves 0.025 sigma per step > MAX_MOVE = 0.02 (V0 = 0): the first graph block is
    flagged unsafe and redone as a graph with a rebuild test every step, the three after it keep that
    test (UNSAFE_HOLD), and the run must give the host loop's trajectory."""
    p = wl.Params(L=20.0, density=0.5, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=25.0, init_steps=0)
    assert graph_against_host_loop(p, start(p), 400) == 1


def graph_against_host_loop(p, snap, steps) -> int:
    """Run ``snap`` ``steps`` steps in graph blocks of 100 and with the host loop (a list test every
    step), float64; assert the same state; return the graph run's unsafe blocks."""
    graph = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    host = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    graph.run(steps)
    host.engine.stepper.host.advance(steps)
    assert same_state(graph.snapshot(), host.snapshot())
    return graph.unsafe_blocks


def test_fast_drive_keeps_its_graph_blocks():
    """Lanes at V0 = 20 (fastest steps 0.023-0.024 sigma over 300 steps): the unchecked steps' bound
    is 1.5 V0 dt = 0.03, so no block is flagged, and the run equals the host loop."""
    p = wl.Params(L=20.0, V0=20.0, ax=1.0, friction_ratio=1.0, init_steps=0)
    assert graph_against_host_loop(p, fast_lanes(p, device=DEV), 300) == 0


def test_small_skin_falls_back_to_a_test_every_step():
    """A skin too small for the margin of the unchecked steps must not use them."""
    p = wl.Params(L=20.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    snap = start(p)
    graph = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", skin=0.1, graph_block=100,
                                        step_path="graph")
    host = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", skin=0.1, graph_block=100,
                                       step_path="graph")
    assert graph.engine.stepper.check_every() == 1
    graph.run(300)
    host.engine.stepper.host.advance(300)
    assert np.array_equal(graph.snapshot().positions, host.snapshot().positions)


# ------------------------------------------------------------------ ensembles, energy
def test_cuda_ensemble_replica_equals_alone():
    base = wl.Params(L=20.0, V0=4.0, ax=5.0, init_steps=200)
    params = [base.replace(V0=v) for v in (2.0, 4.0, 6.0)]
    ens = wl.Ensemble(params, seeds=[0, 1, 2], device=DEV).run(600)
    for r in range(3):
        alone = wl.Simulation(params[r], seed=r, device=DEV).run(600).snapshot()
        e = ens.snapshot(r)
        assert np.array_equal(alone.positions, e.positions)


def test_cuda_ensemble_state_continues_bitwise():
    """The checkpoint path of sweeps on CUDA: an Ensemble restored from its state dict (no list
    stored, rebuilt on restore) continues the captured-graph run bit for bit."""
    base = wl.Params(L=20.0, V0=4.0, init_steps=200)
    params = [base.replace(V0=v, friction_ratio=fr) for v, fr in ((2.0, 1.0), (5.0, 0.2), (8.0, 0.5))]
    straight = wl.Ensemble(params, seeds=[0, 1, 2], device=DEV).run(1200)
    half = wl.Ensemble(params, seeds=[0, 1, 2], device=DEV).run(600)
    resumed = wl.Ensemble.from_state_dict(half.state_dict(), device=DEV).run(600)
    for a, b in zip(straight.snapshots(), resumed.snapshots()):
        assert same_state(a, b)


def test_float32_pair_reciprocal_is_the_division_bitwise_on_cuda():
    """kernels.rcp_f32 on CUDA -- MUFU.RCP and one Newton step, CUDA's IEEE division without its
    slow-path test -- gives the bits of ``1.0f / x`` and numpy's division over its whole range
    (2^-126 <= |x| < 2^126, 2 M values): the pair force's reciprocal changes no bit of a trajectory."""
    assert reciprocal_mismatches("cuda:0") == ""


def test_cuda_float32_energy_conservation():
    p = wl.Params(L=20.0, density=0.8, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=2.0, init_steps=0)
    sim = wl.Simulation(p, device=DEV, seed=2)
    e0, k0 = sim.thermo()["total_energy"], sim.kinetic_energy()
    sim.run(4000)
    # float64 conserves to ~1e-5 of K0 over t = 4 (test_core); float32 rounding adds a random walk of
    # ~1e-7 relative per step: sqrt(4000) * 1e-7 * (E/K0 ~ 2) ~ 1e-5; 1e-3 leaves room for the drift
    assert abs(sim.thermo()["total_energy"] - e0) / k0 < 1e-3


# ------------------------------------------------------------------ the command line on CUDA
CLI_PARAMS = {"L": 16.0, "V0": 4.0, "ax": 5.0, "friction_ratio": 1.0, "init_steps": 200}
CLI_RUN = {"steps": 1600, "trajectory_every": 400, "thermo_every": 400, "checkpoint_every": 800,
           "movie": False, "plot": False}


def test_cli_run_and_resume_on_cuda(tmp_path, capsys):
    """`warplane run CONFIG --device cuda:0`: its files; the checkpointed state equals the same run
    in-process on cuda:0 bit for bit (blocks of 400 steps = two captured graphs each); Phi in
    thermo.csv is eq. def-phi of the stored frames; a run stopped half way and resumed on cuda:0
    ends with the same files."""
    from reference import simple_order_parameter
    from test_cli import run_main, same_run_outputs, write_config

    from warplane import cli
    from warplane.io import read_checkpoint, read_trajectory

    cfg = write_config(tmp_path / "c.toml", CLI_PARAMS, CLI_RUN)
    out = tmp_path / "out"
    code, err = run_main(["run", cfg, "--out", out, "--device", DEV, "-q"], capsys)
    assert code == 0, err
    state, _ = read_checkpoint(out / "checkpoint.npz")
    assert state["step"] == 1600 and state["precision"] == "float32"
    sim = wl.Simulation(wl.Params(**CLI_PARAMS), device=DEV, seed=0).run(1600)
    mine = sim.state_dict()
    for k in ("x", "vh", "image", "species"):
        assert np.array_equal(state[k], mine[k]), k
    frames = list(read_trajectory(out / "trajectory.gsd"))
    assert [f.step for f in frames] == [0, 400, 800, 1200, 1600]
    thermo = cli.read_thermo(out / "thermo.csv")
    assert np.array_equal(thermo["step"], [0, 400, 800, 1200, 1600])
    for f, phi in zip(frames, thermo["order_parameter"]):
        assert phi == pytest.approx(simple_order_parameter(f, 16), abs=1e-6)
    assert thermo["drift_velocity"][-1] == pytest.approx(sim.thermo()["drift_velocity"], rel=1e-5, abs=1e-6)

    half = tmp_path / "half"
    assert run_main(["run", cfg, "--out", half, "--device", DEV, "--steps", 800, "-q"], capsys)[0] == 0
    code, err = run_main(["resume", half, "--steps", 1600, "--device", DEV, "-q"], capsys)
    assert code == 0, err
    same_run_outputs(out, half, thermo_rtol=1e-12)   # the trajectory and the state bit for bit


def test_cuda_sweep_end_to_end(tmp_path, capsys):
    """`warplane sweep` on cuda:0: the 4 points run as one Ensemble batch; every point's stored series
    is that of its system run alone on cuda:0 (replica = single system, bit for bit in the state; the
    series are float64 atomic reductions, whose order may vary: equal to rounding); the phase labels
    follow from the series; `warplane phase-diagram` tabulates all points."""
    from warplane import cli, sweep
    from warplane.analysis import PHASES, classify_phase

    text = "\n".join(["[params]", "L = 10.0", "init_steps = 200",
                      "[sweep]", "V0 = [1.0, 4.0]", "friction_ratio = [0.2, 1.0]", "seeds = [0]",
                      "[run]", 'name = "cuda-sweep"', "steps = 1000", "thermo_every = 100"]) + "\n"
    toml = tmp_path / "sweep.toml"
    toml.write_text(text)
    out = tmp_path / "sweep"
    code = cli.main(["sweep", str(toml), "--out", str(out), "--device", DEV, "-q"])
    _, err = capsys.readouterr()
    assert code == 0, err
    cfg = sweep.SweepConfig.from_dict({"params": {"L": 10.0, "init_steps": 200},
                                       "sweep": {"V0": [1.0, 4.0], "friction_ratio": [0.2, 1.0], "seeds": [0]},
                                       "run": {"steps": 1000, "thermo_every": 100}}, name="cuda-sweep")
    results = {r["key"]: r for r in sweep.load_results(out)}
    points = cfg.points()
    assert sorted(results) == sorted(pt.key for pt in points)
    for pt in points:
        r = results[pt.key]
        assert r["device"] == DEV and r["replicas_in_batch"] == 4
        s = sweep.load_series(out, pt.key)
        assert list(s["step"]) == list(range(0, 1001, 100))
        alone = wl.Simulation(pt.params, seed=pt.seed, device=DEV)
        for k, step in enumerate(s["step"]):
            alone.run(int(step) - alone.step)
            th = alone.thermo()
            assert s["order_parameter"][k] == pytest.approx(th["order_parameter"], rel=1e-12)
            assert s["order_parameter_y"][k] == pytest.approx(th["order_parameter_y"], rel=1e-12)
            assert s["drift_velocity"][k] == pytest.approx(th["drift_velocity"], rel=1e-9, abs=1e-12)
        assert r["phase"] in PHASES
        assert r["phase"] == classify_phase(s, pt.params, t_min=0.5)
    code = cli.main(["phase-diagram", str(out), "-q"])
    capsys.readouterr()
    assert code == 0
    with open(out / "phase_diagram.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    assert (out / "phase_diagram.png").read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------ the Yukawa potential on the GPU
@pytest.mark.parametrize("builder", ["cells", "hashgrid"])
def test_cuda_yukawa_forces_and_energy_match_all_pairs_reference(builder):
    """The potential seam on cuda:0: Yukawa (kappa = 4, cut-off 3) forces and energy against the numpy
    table's O(N^2) sum (test_potentials' reference), float64."""
    from test_potentials import YUKAWA, _gas, reference_forces as yukawa_reference

    rng = np.random.default_rng(11)
    L = 14.0
    pos = _gas(rng, 120, L, 0.8, [[0.05, 7.0], [L - 0.9, 7.0], [4.0, 4.0], [4.0 + 3.0 - 1e-7, 4.0]])
    p = wl.Params(L=L, density=len(pos) / L ** 2, **YUKAWA)
    f_ref, _, e_ref = yukawa_reference(pos, L, p)
    scale = np.abs(f_ref).max()
    sim = wl.Simulation.from_snapshot(p, wl.Snapshot(pos, np.zeros((len(pos), 2)), np.tile([1, -1], len(pos) // 2), L),
                                      device=DEV, precision="float64", neighbor_builder=builder)
    np.testing.assert_allclose(sim.forces(), f_ref, rtol=1e-10, atol=1e-10 * scale)
    assert sim.potential_energy() == pytest.approx(e_ref, rel=1e-11, abs=1e-11)


# ------------------------------------------------------------------ the replica-block path (warplane.steppers.blocks)
@pytest.mark.parametrize("precision, cluster", [("float64", 0), ("float32", 0), ("float32", 1), ("float64", 2)])
def test_blocks_equal_graph_bitwise(precision, cluster):
    """One thread block (or cluster) a replica, 200 steps a launch, the rebuild test after every step: the
    same trajectory as the captured graph blocks (launch per step, test every 4 steps), bit for bit, for
    replicas of different drive and friction (whose lists are rebuilt at different steps); on the
    plan's clusters of 16 blocks (0) and on explicit plans of 1 and 2 blocks a replica."""
    from warplane.plan import block_size, plan_for

    base = wl.Params(L=20.0, V0=4.0, ax=5.0, init_steps=200)
    params = [base.replace(V0=v, friction_ratio=fr) for v, fr in ((2.0, 1.0), (5.0, 0.2), (8.0, 0.5), (12.0, 1.0))]
    plan = plan_for(base.N, 4, DEV, precision, step_path="blocks")
    if cluster:
        plan = plan.replace(cluster=cluster, block_dim=block_size(base.N, cluster))
    graph = wl.Ensemble(params, seeds=[0, 1, 2, 3], device=DEV, precision=precision, step_path="graph")
    blocks = wl.Ensemble(params, seeds=[0, 1, 2, 3], device=DEV, precision=precision, step_path=plan)
    assert graph.engine.stepper.path == "graph" and blocks.engine.stepper.path == "blocks"
    for a, b in zip(graph.snapshots(), blocks.snapshots()):  # the initial protocol ran on each path
        assert same_state(a, b)
    x0 = graph.snapshot(3).positions
    graph.run(1001)   # an odd count: the blocks' parity, the graph's host-stepped rest
    blocks.run(1001)
    want = cluster or (16 if wp.get_device(DEV).arch >= 90 else 1)  # 4 replicas: non-portable clusters of 16
    assert blocks.engine.stepper.cluster == want and blocks.engine.stepper.block_dim >= 32  # a warp or more
    for a, b in zip(graph.snapshots(), blocks.snapshots()):
        assert same_state(a, b)
        assert np.array_equal(a.images, b.images)
    moved = blocks.snapshot(3).positions - x0
    moved -= 20.0 * np.round(moved / 20.0)
    assert np.abs(moved).max() > 1.0  # far beyond the skin: lists were rebuilt inside the blocks


def test_real_graph_capture_with_the_conditional_rebuild_node(monkeypatch):
    """The graph path really captures: wp.ScopedCapture records graph_block steps with a
    wp.capture_if rebuild node every CHECK_EVERY steps, the graph is replayed from its cache (one
    capture for a whole run), a grown list is a new cache key (a new capture), and the run equals the
    host loop bit for bit.  Fails if the path silently falls back to host stepping."""
    from warplane.steppers.graphs import CHECK_EVERY

    p, snap, _ = stored_reference()
    sim = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    host = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100, step_path="graph")
    g = sim.engine.stepper
    assert g.path == "graph" and g.graph_block == 100
    ifs, launches = [], []
    real_if, real_launch = wp.capture_if, wp.capture_launch
    monkeypatch.setattr(wp, "capture_if", lambda *a, **kw: (ifs.append(1), real_if(*a, **kw))[1])
    monkeypatch.setattr(wp, "capture_launch", lambda graph: (launches.append(type(graph).__name__), real_launch(graph))[1])
    sim.run(1000)
    # a capture a kind of block (25 conditional nodes at CHECK_EVERY = 4), replayed from the cache
    assert len(g._graphs) >= 1 and len(ifs) == sum(100 // key[0] for key in g._graphs)
    assert any(key[0] == CHECK_EVERY for key in g._graphs)
    assert launches == ["Graph"] * (10 + g.unsafe_blocks)              # replays of a real wp.Graph
    host.engine.stepper.host.advance(1000)
    assert same_state(sim.snapshot(), host.snapshot())
    nl = sim.engine.state.nlist                                        # a grown list: a new capture
    nl.capacity = 2
    nl.nbr = wp.zeros((2, sim.engine.state.N), dtype=int, device=DEV)
    sim.engine.state.rebuild.fill_(1)
    sim.run(200)
    assert nl.capacity > 2 and len(g._graphs) >= 2


def test_blocks_list_and_cell_overflow_grow_and_redo_the_chunk():
    """Row capacity 2 and cell capacity 1 on the block path: the first rebuild inside the blocks
    overflows, the chunk is redone from its start after both grew, and the run equals the graph
    path's, bit for bit."""
    p, snap, _ = stored_reference()
    ref = wl.Simulation.from_snapshot(p, snap, device=DEV, precision="float64", graph_block=100).run(400)
    eng = Engine.from_snapshots([p], [snap], [0], device=DEV, precision="float64", graph_block=100,
                                          step_path="blocks")
    nl = eng.state.nlist
    nl.capacity = 2
    nl.nbr = wp.zeros((2, eng.state.N), dtype=int, device=DEV)
    nl.cell_capacity = 1
    nl.cell_members = wp.zeros((nl.cell_count.shape[0], 1), dtype=int, device=DEV)
    eng.state.rebuild.fill_(1)
    eng.run(400)
    assert nl.capacity > 2 and nl.cell_capacity > 1
    assert same_state(eng.snapshots()[0], ref.snapshot())


def test_blocks_nan_stops_at_its_exact_step():
    base = wl.Params(L=20.0, V0=4.0, ax=5.0, init_steps=0)
    eng = Engine.initial([base, base.replace(V0=6.0)], [0, 1], device=DEV, step_path="blocks",
                                   graph_block=100)
    x = eng.state.x[eng.state.parity].numpy()
    x[7, 0] = np.nan
    eng.state.x[eng.state.parity].assign(x)
    with pytest.raises(wl.SimulationError, match="at step 1 ") as err:
        eng.run(300)
    assert err.value.step == 1 and eng.step == 1


def test_auto_takes_the_plan_for_each_size_on_cuda():
    """"auto" is plan_for's choice for the device: small replicas on the replica blocks (several
    threads a block, clusters and their barriers on sm_90), large ones on the captured graphs, the
    hashgrid builder on the graphs; the stepper is the plan's (no silent fallback)."""
    from warplane.plan import BLOCKS_UP_TO, plan_for

    small = wl.Params(L=12.0, init_steps=0)
    one = wl.Simulation(small, device=DEV)
    many = wl.Ensemble([small] * 8, device=DEV)
    assert one.engine.plan == plan_for(small.N, 1, DEV) and one.engine.stepper.path == "blocks"
    assert many.engine.plan == plan_for(small.N, 8, DEV) and many.engine.stepper.path == "blocks"
    assert one.engine.stepper.block_dim >= 32
    if wp.get_device(DEV).arch >= 90:
        assert one.engine.stepper.cluster == 16 and many.engine.stepper.cluster == 8
    big = wl.Params(L=float(2 * int(BLOCKS_UP_TO[16] ** 0.5 / 2 + 1)), init_steps=0)  # N even, above the threshold
    large = wl.Simulation(big, device=DEV)
    assert large.engine.plan.path == "graph" and large.engine.stepper.path == "graph"
    hashgrid = wl.Ensemble([small] * 8, device=DEV, neighbor_builder="hashgrid")
    assert hashgrid.engine.stepper.path == "graph"
    for sim in (one, many, large):
        sim.run(300)
        assert sim.step == 300


def test_one_system_takes_a_cluster_of_16_or_8_where_the_device_cannot_launch_16(monkeypatch):
    """A few replicas run on non-portable clusters of 16 blocks where the device launches them
    (plan.cluster_size, checked with wp.get_cuda_max_cluster_dim before the first launch); where it
    cannot (stood in for here), on clusters of 8 -- the same trajectory either way, bit for bit."""
    from warplane.plan import plan_for

    p = wl.Params(L=40.0, V0=4.0, ax=5.0, init_steps=200)
    wide = wl.Simulation(p, device=DEV, precision="float64")
    wide.run(600)
    real = wp.get_cuda_max_cluster_dim
    monkeypatch.setattr(wp, "get_cuda_max_cluster_dim", lambda *a, **kw: 1)
    narrow = wl.Simulation(p, device=DEV, precision="float64")
    narrow.run(600)
    assert wide.engine.stepper.path == narrow.engine.stepper.path == "blocks"
    if wp.get_device(DEV).arch >= 90:
        assert wide.engine.stepper.cluster == 16 and narrow.engine.stepper.cluster == 8
    a, b = wide.snapshot(), narrow.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    # asked for in a plan, a size the device cannot launch is a clear error
    if wp.get_device(DEV).arch >= 90:
        plan = plan_for(p.N, 1, DEV, step_path="blocks")
        assert plan.cluster == 16
        with pytest.raises(ValueError, match="Plan.cluster = 16: .* cannot launch"):
            wl.Simulation(p, device=DEV, precision="float64", step_path=plan)
    monkeypatch.setattr(wp, "get_cuda_max_cluster_dim", real)
