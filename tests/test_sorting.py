"""Spatial sorting of the particles (warplane.sorting): the order users see is the original one,
sorted and unsorted runs keep the same trajectory bit for bit (neighbour rows sorted by tag), states
round-trip, replicas keep their index ranges."""

import numpy as np
import pytest
import warp as wp

import warplane as wl
from warplane import io
from warplane.config import RunConfig, config_from_dict
from warplane.sorting import hilbert_index_host, sort_period

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])
STEPS = 400  # on CUDA two graph blocks of 200 (sort_every is rounded up to whole blocks there)
# where the start state is made: on a GPU machine its CUDA variants then need no CPU compiler
# (run them there with -k cuda)
START_DEVICE = DEVICES[-1]


@pytest.fixture(scope="module")
def start():
    """A mixed state (100 protocol steps), its particles shuffled so that a sort moves most of them."""
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=100)
    s = wl.Simulation(p, seed=3, device=START_DEVICE, precision="float64").snapshot()
    perm = np.random.default_rng(0).permutation(s.N)
    return p, wl.Snapshot(s.positions[perm], s.velocities[perm], s.species[perm], s.L, s.time, s.step,
                          s.images[perm])


def pair(start, device, sort_every=50):
    p, snap = start
    kw = dict(device=device, precision="float64")
    return (wl.Simulation.from_snapshot(p, snap, **kw),
            wl.Simulation.from_snapshot(p, snap, sort_every=sort_every, **kw))


def unwrapped(snap):
    return snap.positions + snap.L * snap.images


def slot_keys(engine):
    """Hilbert keys of the slots (host twin of the sort kernel), per replica."""
    p = engine.params[0]
    nc = int(p.L // p.sigma)
    bits = max(1, (nc - 1).bit_length())
    x = engine.state.x[engine.state.parity].numpy()
    cells = np.clip((x[:, :2] * (nc / p.L)).astype(int), 0, nc - 1)
    return np.array([hilbert_index_host(int(cx), int(cy), bits) for cx, cy in cells]).reshape(engine.R, -1)


# ---------------------------------------------------------------------------------- options
@pytest.mark.parametrize("bad", [-1, 1.5, True, "100"])
def test_sort_every_must_be_a_non_negative_integer(bad):
    p = wl.Params(L=10.0, init_steps=0)
    with pytest.raises(ValueError, match="sort_every must be an integer >= 0"):
        wl.Simulation(p, sort_every=bad)
    with pytest.raises(ValueError, match="sort_every must be an integer >= 0"):
        wl.Ensemble([p, p], sort_every=bad)


def test_sort_every_none_is_the_plans():
    """None (the default) takes Plan.sort_every: off on the CPU's host loop and on an explicit plan
    without it, the plan's period on one with it (a Plan passed as step_path)."""
    from warplane.plan import Plan

    p = wl.Params(L=10.0, init_steps=0)
    assert wl.Simulation(p).sort_every == 0
    assert wl.Simulation(p, step_path=Plan("host", sort_every=70)).sort_every == 70
    assert wl.Simulation(p, step_path=Plan("host", sort_every=70), sort_every=0).sort_every == 0


def test_run_config_key_and_its_check():
    with pytest.raises(ValueError, match="run key 'sort_every' must be an integer >= 0"):
        RunConfig(steps=10, sort_every=-5)
    cfg = config_from_dict({"params": {"L": 20.0}, "run": {"steps": 10, "sort_every": 300}})
    assert cfg.run.sort_every == 300 and cfg.to_dict()["run"]["sort_every"] == 300
    # not given (the default: the plan's): not written, so config.toml files of runs without it do not change
    assert "sort_every" not in config_from_dict({"params": {}, "run": {"steps": 10}}).to_dict()["run"]


def test_the_period_is_rounded_up_to_whole_graph_blocks_on_cuda():
    assert sort_period(300, None) == 300 and sort_period(300, 200) == 400 and sort_period(200, 200) == 200


def test_off_by_default_and_then_nothing_is_permuted(start):
    plain, _ = pair(start, "cpu")
    plain.run(100)
    assert plain.sort_every == 0 and plain.engine._order.tag is None and plain.engine._order.sorts == 0
    assert plain.state_dict()["sort_every"] == 0 and "tag" not in plain.state_dict()


# ---------------------------------------------------------------------------------- the sort
@pytest.mark.parametrize("device", DEVICES)
def test_a_sort_only_permutes_the_slots_read_outs_keep_the_original_order(start, device):
    plain, srt = pair(start, device)
    srt.engine._order.sort()
    tag = srt.engine._order.host_tag()
    assert np.array_equal(np.sort(tag), np.arange(srt.N)) and np.count_nonzero(tag != np.arange(srt.N)) > srt.N // 2
    assert np.all(np.diff(slot_keys(srt.engine)[0]) >= 0)        # the slots follow the Hilbert curve
    a, b = plain.snapshot(), srt.snapshot()
    assert np.array_equal(a.positions, b.positions)               # bit for bit: a permutation and back
    assert np.array_equal(a.species, b.species) and np.array_equal(a.images, b.images)
    # forces and v_n are sums over neighbour rows sorted by tag: the same sums, bit for bit
    assert np.array_equal(b.velocities, a.velocities)
    assert np.array_equal(srt.forces(), plain.forces())
    # the pair energy is a sum over the slots (a thermo sum): the same to round-off
    assert srt.potential_energy() == pytest.approx(plain.potential_energy(), rel=1e-12)
    assert srt.order_parameter() == plain.order_parameter()       # integer strip counts
    sa, sb = plain.state_dict(), srt.state_dict()
    for k in ("x", "vh", "image", "species"):
        assert np.array_equal(sa[k], sb[k]), k                    # states are in the original order too


@pytest.mark.parametrize("device", DEVICES)
def test_sorted_and_unsorted_runs_keep_the_same_trajectory_bit_for_bit(start, device):
    plain, srt = pair(start, device)
    plain.run(STEPS)
    srt.run(STEPS)
    assert srt.engine._order.sorts >= 2
    a, b = plain.snapshot(), srt.snapshot()
    assert np.array_equal(a.species, b.species) and np.array_equal(a.images, b.images)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    # a thermo sum runs over the slots: the same to round-off only
    assert srt.thermo()["drift_velocity"] == pytest.approx(plain.thermo()["drift_velocity"], rel=1e-9)
    # and a sorted run is deterministic: it repeats bit for bit
    again = pair(start, device)[1].run(STEPS)
    assert np.array_equal(again.snapshot().positions, b.positions)
    assert np.array_equal(again.engine._order.host_tag(), srt.engine._order.host_tag())


@pytest.mark.parametrize("variant", ["full_rows", "blocks", "hashgrid", "per_particle_cells"])
def test_sorting_keeps_the_trajectory_bit_for_bit_on_the_other_kernels(start, variant):
    """The CUDA kernels run here on the CPU: the full-row step (the graph path's kernel), the replica
    blocks, the hashgrid builder and the per-particle cells builder, sorted against unsorted."""
    p, snap = start
    kw = dict(device="cpu", precision="float64")
    if variant == "blocks":
        kw["step_path"] = "blocks"
    if variant == "hashgrid":
        kw["neighbor_builder"] = "hashgrid"
    sims = [wl.Simulation.from_snapshot(p, snap, sort_every=se, **kw) for se in (0, 50)]
    for sim in sims:
        if variant == "full_rows":
            sim.engine.state.serial_step = False
        if variant == "per_particle_cells":
            sim.engine.state.nlist.serial_build = False
        sim.run(150)
    assert sims[1].engine._order.sorts >= 2
    a, b = (s.snapshot() for s in sims)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    assert np.array_equal(a.images, b.images)


def test_sorts_happen_at_multiples_of_sort_every(start):
    _, srt = pair(start, "cpu", sort_every=30)
    seen = []
    orig = srt.engine._order.sort
    srt.engine._order.sort = lambda: (seen.append(srt.step), orig())
    srt.run(45).run(50)   # the second run starts between two multiples
    assert seen == [0, 30, 60, 90]


# ---------------------------------------------------------------------------------- state
@pytest.mark.parametrize("device", DEVICES)
def test_state_dict_round_trip_with_sorting_continues_bit_for_bit(start, device, tmp_path):
    _, straight = pair(start, device)
    straight.run(2 * STEPS)
    _, half = pair(start, device)
    half.run(STEPS)
    state = half.state_dict()
    assert state["sort_every"] == 50 and state["tag"].dtype == np.int32
    assert np.array_equal(state["species"], start[1].species)    # the original order
    resumed = wl.Simulation.from_state_dict(state, device=device)
    assert resumed.sort_every == 50
    resumed.run(STEPS)
    io.save_checkpoint(half, tmp_path / "c.npz")
    from_file = io.load_checkpoint(tmp_path / "c.npz", device=device).run(STEPS)
    for sim in (resumed, from_file):
        a, b = straight.state_dict(), sim.state_dict()
        assert a.keys() == b.keys()
        for k in a:
            assert np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k], k


def test_a_state_without_tag_written_before_sorting_loads(start):
    plain, _ = pair(start, "cpu")
    plain.run(100)
    old = {k: v for k, v in plain.state_dict().items() if k not in ("sort_every", "tag")}
    restored = wl.Simulation.from_state_dict(old)
    assert restored.sort_every == 0 and restored.engine._order.tag is None
    restored.run(100)
    plain.run(100)
    assert np.array_equal(restored.snapshot().positions, plain.snapshot().positions)
    # a bad tag is refused
    bad = dict(plain.state_dict(), tag=np.zeros(plain.N, np.int32))
    with pytest.raises(ValueError, match="permutation"):
        wl.Simulation.from_state_dict(bad)


# ---------------------------------------------------------------------------------- replicas
@pytest.mark.parametrize("device", DEVICES)
def test_sorted_ensemble_replicas_are_sorted_simulations_and_keep_their_ranges(device):
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=100)
    params = [p, p.replace(V0=2.0, friction_ratio=1.0)]
    ens = wl.Ensemble(params, seeds=[5, 6], device=device, sort_every=50).run(STEPS)
    sims = [wl.Simulation(q, seed=s, device=device, sort_every=50).run(STEPS) for q, s in zip(params, [5, 6])]
    n = ens.N
    tag = ens.engine._order.host_tag()
    assert ens.engine._order.sorts >= 2
    for r in range(2):
        assert np.all(tag[r * n:(r + 1) * n] // n == r)          # every replica stays in its range
        assert np.array_equal(tag[r * n:(r + 1) * n] - r * n, sims[r].engine._order.host_tag())
        a, b = ens.snapshot(r), sims[r].snapshot()
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
        assert np.array_equal(a.species, b.species) and np.array_equal(a.images, b.images)
    # a replica's state continues as that replica does
    one = wl.Simulation.from_state_dict(ens.engine.state_dict(replica=1), device=device)
    one.run(100)
    ens.run(100)
    assert np.array_equal(one.snapshot().positions, ens.snapshot(1).positions)
    ens.engine._order.sort()
    assert np.all(np.diff(slot_keys(ens.engine), axis=1) >= 0)   # each replica along the curve
    assert np.all(ens.engine._order.host_tag() // n == np.arange(2 * n) // n)


def test_gsd_frames_of_a_sorted_run_are_in_the_original_order(start, tmp_path):
    plain, srt = pair(start, "cpu")
    srt.engine._order.sort()
    frames = {}
    for name, sim in (("plain", plain), ("sorted", srt)):
        with io.GSDWriter(tmp_path / f"{name}.gsd", sim) as writer:
            writer.write()
        frames[name] = io.read_frame(tmp_path / f"{name}.gsd")[0]
    a, b = frames["plain"], frames["sorted"]
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.species, b.species)
    assert np.array_equal(a.images, b.images) and np.array_equal(b.species, start[1].species)


def test_load_state_takes_a_sorted_state_into_an_unsorted_engine_bit_for_bit(start):
    """Engine.load_state of a state whose particles were sorted (its tag a permutation) into an engine
    that never sorts: the run continues as the sorted one does, bit for bit (the rows follow the tags)."""
    plain, srt = pair(start, "cpu")
    srt.run(STEPS)
    state = srt.state_dict()
    assert state["sort_every"] == 50 and "tag" in state
    plain.engine.load_state(state)
    assert plain.sort_every == 0 and plain.engine.state.by_tag
    plain.run(STEPS)
    srt.run(STEPS)
    a, b = plain.snapshot(), srt.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def test_a_sort_inside_the_initial_protocol_keeps_its_zero_drive_and_the_trajectory():
    """Sorts that fall inside the initial protocol (a_x = a_y = V0 = 0 there) leave its parameters
    alone: the protocol and the driven run after it are the unsorted ones, bit for bit."""
    p = wl.Params(L=10.0, init_steps=100, V0=4.0, friction_ratio=0.5)
    plain = wl.Simulation(p, seed=0, precision="float64")
    srt = wl.Simulation(p, seed=0, precision="float64", sort_every=30)
    assert srt.engine._order.sorts >= 3                            # at protocol steps 0, 30, 60, 90
    for _ in range(2):
        a, b = plain.snapshot(), srt.snapshot()
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
        plain.run(100)
        srt.run(100)


@pytest.mark.skipif(not wp.is_cuda_available(), reason="needs CUDA")
@pytest.mark.parametrize("path", ["graph", "blocks"])
def test_cuda_sorted_runs_keep_the_trajectory_on_each_step_path(start, path):
    """On CUDA, on the graph path (its captured graphs recaptured for the tag-ordered builds after the
    first sort) and on the replica blocks: sorted and unsorted runs, bit for bit."""
    p, snap = start
    kw = dict(device="cuda:0", precision="float64", step_path=path)
    plain = wl.Simulation.from_snapshot(p, snap, **kw).run(2 * STEPS)
    srt = wl.Simulation.from_snapshot(p, snap, sort_every=200, **kw).run(2 * STEPS)
    assert srt.engine._order.sorts >= 3 and srt.engine.state.by_tag
    a, b = plain.snapshot(), srt.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
