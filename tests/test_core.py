"""Core engine against independent references: O(N^2) numpy forces, analytic free-particle
relaxation, exact momentum decay, energy conservation, reproducibility."""

import math

import numpy as np
import pytest

import warplane as wl
from reference import (cutoff_of, fast_lanes, largest_neighbour_count, random_gas, reference_forces,
                       simple_order_parameter, snapshot_of)

# ---------------------------------------------------------------------------------- forces


@pytest.mark.parametrize("potential", ["wca", "lj"])
@pytest.mark.parametrize("builder", ["hashgrid", "cells"])
def test_forces_and_energy_match_all_pairs_reference(potential, builder):
    rng = np.random.default_rng(3)
    L = 12.0
    # pairs across the periodic boundary and right at the cut-off, then a random gas around them
    rc = cutoff_of(potential)  # the table's
    fixed = [[0.05, 5.0], [L - 0.9, 5.0],  # distance 0.95 across x = 0
             [6.0, 0.1], [6.0, L - 0.95],  # distance 1.05 across y = 0
             [3.0, 3.0], [3.0 + rc - 1e-7, 3.0],  # just inside the cut-off
             [9.0, 9.0], [9.0 + rc + 1e-7, 9.0]]  # just outside
    pos = random_gas(80, L, rng, rmin=0.85 if potential == "wca" else 0.9, fixed=fixed)
    p = wl.Params(L=L, density=len(pos) / L ** 2, potential=potential)
    sim = wl.Simulation.from_snapshot(p, snapshot_of(pos, L), neighbor_builder=builder)
    f_ref, e_ref = reference_forces(pos, L, potential)
    np.testing.assert_allclose(sim.forces(), f_ref, rtol=1e-10, atol=1e-10)
    assert sim.potential_energy() == pytest.approx(e_ref, rel=1e-12, abs=1e-12)
    # Newton's third law: the total force vanishes
    assert np.abs(sim.forces().sum(axis=0)).max() < 1e-9


@pytest.mark.parametrize("potential", ["wca", "lj"])
def test_forces_and_energy_in_other_units_match_reference(potential):
    """sigma, epsilon and m other than 1: the kernels must scale lengths by sigma and energies by
    epsilon exactly as the reference does (a kernel that ignored either would be off by the ratio)."""
    sigma, eps = 1.3, 0.7
    rng = np.random.default_rng(5)
    L = 12.0 * sigma
    pos = random_gas(70, L, rng, rmin=(0.85 if potential == "wca" else 0.9) * sigma)
    p = wl.Params(L=L, density=len(pos) / L ** 2, potential=potential, sigma=sigma, epsilon=eps, mass=2.5)
    sim = wl.Simulation.from_snapshot(p, snapshot_of(pos, L))
    f_ref, e_ref = reference_forces(pos, L, potential, eps=eps, sigma=sigma)
    assert np.abs(f_ref).max() > 1.0 and abs(e_ref) > 1.0  # the configuration does interact
    np.testing.assert_allclose(sim.forces(), f_ref, rtol=1e-10, atol=1e-10)
    assert sim.potential_energy() == pytest.approx(e_ref, rel=1e-12, abs=1e-12)
    # kinetic energy carries the mass: (m/2) sum v^2
    vel = rng.normal(size=pos.shape)
    sim2 = wl.Simulation.from_snapshot(p, snapshot_of(pos, L, vel=vel))
    assert sim2.kinetic_energy() == pytest.approx(0.5 * 2.5 * np.sum(vel ** 2), rel=1e-12)


def test_pair_force_value_across_boundary():
    L = 10.0
    pos = np.array([[0.05, 5.0], [L - 0.95, 5.0], [5.0, 1.0], [5.0, 8.0]])  # first pair at r = 1
    p = wl.Params(L=L, density=4 / L ** 2)
    f = wl.Simulation.from_snapshot(p, snapshot_of(pos, L)).forces()
    # WCA at r = sigma: |F| = 24 eps (2 - 1) / sigma = 24, repulsive: particle 0 pushed to +x
    np.testing.assert_allclose(f[0], [24.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(f[1], [-24.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(f[2:], 0.0, atol=0)


# ---------------------------------------------------------------------------------- free particle


def free_pair(ax, friction_ratio, V0, dt, v0=(0.5, 3.0), mass=1.0, sigma=1.0):
    L = 10.0
    p = wl.Params(L=L, density=2 / L ** 2, V0=V0, ax=ax, friction_ratio=friction_ratio, dt=dt, mass=mass,
                  sigma=sigma)
    vel = np.array([v0, v0], dtype=float)
    snap = snapshot_of(np.array([[2.0, 2.0], [7.0, 7.0]]), L, vel=vel, species=np.array([1, -1]))
    return wl.Simulation.from_snapshot(p, snap, skin=0.3), p


@pytest.mark.parametrize("friction_ratio", [1.0, 0.2, 0.0])
def test_free_particle_relaxes_exponentially(friction_ratio):
    """u -> s V0 and v -> 0 with rates a_x/m and a_y/m (eq. cov without interactions)."""
    ax, V0, t = 1.5, 5.0, 1.0
    sim, p = free_pair(ax, friction_ratio, V0, 0.001)
    sim.run(1000)
    v = sim.snapshot().velocities
    s = np.array([1, -1])
    u_exact = s * V0 + (0.5 - s * V0) * math.exp(-ax * t)
    v_exact = 3.0 * math.exp(-p.ay * t)
    assert np.max(np.abs(v[:, 0] - u_exact)) < 1e-5
    assert np.max(np.abs(v[:, 1] - v_exact)) < 1e-5
    if friction_ratio == 0.0:
        assert np.all(v[:, 1] == 3.0)


@pytest.mark.parametrize("mass,sigma", [(2.5, 1.0), (0.4, 1.2)])
def test_free_particle_relaxes_with_rate_a_over_m(mass, sigma):
    """With m != 1 the relaxation rates are a_x/m and a_y/m (eq. cov: m dv/dt = -a (v - w)); the
    dt = 0.001 trapezoidal scheme is within 1e-5 of the analytic solution at t = 1 (as for m = 1)."""
    ax, fr, V0, t = 1.5, 0.4, 5.0, 1.0
    sim, p = free_pair(ax, fr, V0, 0.001, mass=mass, sigma=sigma)
    sim.run(1000)
    v = sim.snapshot().velocities
    s = np.array([1, -1])
    u_exact = s * V0 + (0.5 - s * V0) * math.exp(-ax * t / mass)
    v_exact = 3.0 * math.exp(-fr * ax * t / mass)
    assert np.max(np.abs(v[:, 0] - u_exact)) < 1e-5
    assert np.max(np.abs(v[:, 1] - v_exact)) < 1e-5
    x_exact = 2.0 + V0 * t + (0.5 - V0) * (1 - math.exp(-ax * t / mass)) * mass / ax
    assert abs(sim.snapshot().unwrapped_positions()[0, 0] - x_exact) < 1e-5


def test_free_particle_error_is_second_order():
    ax, V0 = 1.5, 5.0
    errs = []
    for dt in (0.004, 0.002):
        sim, _ = free_pair(ax, 1.0, V0, dt)
        sim.run(round(1.0 / dt))
        u = sim.snapshot().velocities[0, 0]
        errs.append(abs(u - (V0 + (0.5 - V0) * math.exp(-ax))))
    order = math.log2(errs[0] / errs[1])
    assert 1.9 < order < 2.1, (errs, order)


def test_free_particle_position_matches_analytic():
    ax, V0, t = 1.5, 5.0, 1.0
    sim, _ = free_pair(ax, 1.0, V0, 0.001)
    x0 = 2.0
    sim.run(1000)
    snap = sim.snapshot()
    x_exact = x0 + V0 * t + (0.5 - V0) * (1 - math.exp(-ax * t)) / ax
    assert abs(snap.unwrapped_positions()[0, 0] - x_exact) < 1e-5


# ---------------------------------------------------------------------------------- momentum, energy


@pytest.mark.parametrize("units", [{}, {"mass": 2.0, "sigma": 1.1, "epsilon": 0.8}])
def test_total_transverse_momentum_decays_exactly(units):
    """Pair forces cancel, so sum v_y obeys d/dt sum v_y = -a_y/m sum v_y: per step the factor is
    exactly (1 - h)/(1 + h), h = a_y dt / 2m, of the trapezoidal friction update."""
    L = 12.0 * units.get("sigma", 1.0)
    p = wl.Params(L=L, density=144 / L ** 2, V0=3.0, friction_ratio=0.5, init_steps=300, **units)
    sim = wl.Simulation(p, seed=4)
    vy0 = sim.snapshot().velocities[:, 1].sum()
    assert abs(vy0) > 1.0  # the initial protocol does not zero the momentum (paper does not either)
    n = 2000
    sim.run(n)
    h = p.ay * p.dt / (2 * p.mass)
    expected = vy0 * ((1 - h) / (1 + h)) ** n
    vy = sim.snapshot().velocities[:, 1].sum()
    assert vy == pytest.approx(expected, rel=1e-8, abs=1e-9)
    assert abs(vy) < abs(vy0) * math.exp(-p.ay * n * p.dt / p.mass) * 1.001


@pytest.mark.parametrize("potential", ["wca", "lj"])
def test_energy_conserved_without_friction_and_drive(potential):
    """With a_x = a_y = V0 = 0 velocity Verlet conserves E up to O(dt^2) fluctuations."""
    p = wl.Params(L=10.0, density=0.8, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=2.0, init_steps=0,
                  potential=potential)
    sim = wl.Simulation(p, seed=2)
    e = []
    kinetic0 = sim.kinetic_energy()
    for _ in range(20):
        th = sim.thermo()
        e.append(th["total_energy"])
        sim.run(250)
    e = np.array(e)
    drift = np.max(np.abs(e - e[0])) / kinetic0
    # bound: |E(t) - E(0)| below 1e-4 of the initial kinetic energy over t = 5 at dt = 0.001
    # (measured: WCA ~1e-5, LJ ~5e-5)
    assert drift < 1e-4, drift


def test_energy_error_shrinks_quadratically_with_dt():
    errs = []
    for dt in (0.002, 0.001):
        p = wl.Params(L=10.0, density=0.8, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=2.0, init_steps=0, dt=dt)
        sim = wl.Simulation(p, seed=2)
        e0 = sim.thermo()["total_energy"]
        worst = 0.0
        for _ in range(10):
            sim.run(round(0.2 / dt))
            worst = max(worst, abs(sim.thermo()["total_energy"] - e0))
        errs.append(worst)
    assert 2.5 < errs[0] / errs[1] < 6.0, errs


# ---------------------------------------------------------------------------------- protocol


def test_initial_protocol_state():
    p = wl.Params(L=10.0, V0=2.0, init_steps=0)
    snap = wl.Simulation(p, seed=7).snapshot()
    assert snap.N == 100 and np.sum(snap.species == 1) == 50
    np.testing.assert_allclose(np.hypot(snap.velocities[:, 0], snap.velocities[:, 1]), 6.0, rtol=1e-12)
    # square lattice of spacing 1
    frac = np.mod(snap.positions - 0.5, 1.0)
    np.testing.assert_allclose(np.minimum(frac, 1 - frac), 0.0, atol=1e-12)
    assert snap.step == 0 and snap.time == 0.0


def test_undamped_initial_relaxation_conserves_energy():
    p = wl.Params(L=10.0, init_steps=0)
    sim0 = wl.Simulation(p, seed=5)
    e0 = sim0.kinetic_energy() + sim0.potential_energy()
    sim = wl.Simulation(p.replace(init_steps=1000), seed=5)
    # after init, the state has the production parameters; energy of the undamped phase is kept
    e1 = sim.kinetic_energy() + sim.potential_energy()
    assert e1 == pytest.approx(e0, rel=1e-4)
    assert sim.step == 0


def test_same_seed_same_bits_different_seed_differs():
    p = wl.Params(L=10.0, V0=4.0, init_steps=200)
    a = wl.Simulation(p, seed=11).run(500).snapshot()
    b = wl.Simulation(p, seed=11).run(500).snapshot()
    c = wl.Simulation(p, seed=12).run(500).snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    assert not np.array_equal(a.positions, c.positions)


def test_state_dict_resume_is_bitwise():
    p = wl.Params(L=10.0, V0=4.0, friction_ratio=0.5, init_steps=100)
    ref = wl.Simulation(p, seed=3).run(800).snapshot()
    sim = wl.Simulation(p, seed=3).run(400)
    sim2 = wl.Simulation.from_state_dict(sim.state_dict())
    out = sim2.run(400).snapshot()
    assert out.step == 800
    assert np.array_equal(out.positions, ref.positions) and np.array_equal(out.velocities, ref.velocities)


def test_from_snapshot_roundtrip_keeps_velocities():
    p = wl.Params(L=10.0, V0=4.0, init_steps=100)
    snap = wl.Simulation(p, seed=1).run(100).snapshot()
    again = wl.Simulation.from_snapshot(p, snap).snapshot()
    np.testing.assert_allclose(again.velocities, snap.velocities, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(again.positions, snap.positions)
    assert again.step == snap.step


# ---------------------------------------------------------------------------------- neighbour list


def test_list_reuse_matches_rebuild_every_step():
    """skin = 0 rebuilds the list at every step; a skin reuses it.  Rows are sorted by neighbour
    index, so the force sums run in the same order: the trajectories agree bit for bit."""
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=0)
    snap = wl.Simulation(p, seed=9).snapshot()
    every = wl.Simulation.from_snapshot(p, snap, skin=0.0)
    reuse = wl.Simulation.from_snapshot(p, snap, skin=0.4)
    every.run(600)
    reuse.run(600)
    assert every.neighbor_list_builds >= 600
    assert reuse.neighbor_list_builds < 60
    a, b = every.snapshot(), reuse.snapshot()
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.velocities, b.velocities)


def test_serial_half_row_step_matches_full_row_step():
    """On CPU each pair is evaluated once (kernels.pair_force_serial); the full-row kernel used on CUDA
    must give the same trajectory up to the summation order (float64 rounding)."""
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=0)
    snap = wl.Simulation(p, seed=9).snapshot()
    half = wl.Simulation.from_snapshot(p, snap)
    full = wl.Simulation.from_snapshot(p, snap)
    full.engine.state.serial_step = False
    assert half.engine.state.serial_step
    half.run(1)
    full.run(1)
    np.testing.assert_allclose(half.snapshot().velocities, full.snapshot().velocities, rtol=0, atol=1e-12)
    half.run(300)
    full.run(300)
    np.testing.assert_allclose(half.snapshot().positions, full.snapshot().positions, rtol=0, atol=1e-8)
    assert np.abs(half.engine.state.f_acc.numpy()).max() == 0.0  # the scatter buffer is left clean


def test_cell_builder_matches_hashgrid_builder():
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=200)
    snap = wl.Simulation(p, seed=9).snapshot()
    a = wl.Simulation.from_snapshot(p, snap, neighbor_builder="hashgrid").run(500).snapshot()
    b = wl.Simulation.from_snapshot(p, snap, neighbor_builder="cells").run(500).snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def _list_arrays(sim):
    """(rows with the slots past each count set to -1, counts, row starts) of the Verlet list."""
    nl = sim.engine.state.nlist
    nbr, count = nl.nbr.numpy().copy(), nl.count.numpy().copy()
    nbr[np.arange(nbr.shape[0])[:, None] >= count[None, :]] = -1
    return nbr, count, nl.first.numpy().copy()


def test_one_thread_cpu_build_matches_the_per_particle_kernels_and_stores_row_starts():
    """The CPU's one-thread cells build (kernels.build_cells_serial, each pair tested once) fills the
    same rows and counts as the per-particle kernels CUDA launches (bin_particles, build_list_cells,
    run here on the CPU with serial_build off) and the hashgrid builder, and so the same trajectory;
    every builder stores where each sorted row's j > i part starts, equal to an independent numpy
    count and to neighbors.row_first.  (Slots past a row's count are scratch: not compared.)"""
    from warplane.neighbors import row_first

    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=200)
    snap = wl.Simulation(p, seed=9).snapshot()
    one = wl.Simulation.from_snapshot(p, snap)
    per = wl.Simulation.from_snapshot(p, snap)
    hg = wl.Simulation.from_snapshot(p, snap, neighbor_builder="hashgrid")
    assert one.engine.state.nlist.serial_build
    per.engine.state.nlist.serial_build = False
    for sim in (one, per, hg):
        sim.run(300)
        assert sim.engine.neighbor_list_builds >= 3
        sim.engine.state.rebuild.fill_(1)
        sim.engine.state.ensure_list()
    a, b, c = _list_arrays(one), _list_arrays(per), _list_arrays(hg)
    for u, v, w in zip(a, b, c):
        assert np.array_equal(u, v) and np.array_equal(u, w)
    nbr, count, first = a
    n = len(count)
    for i in range(n):
        row = nbr[:count[i], i]
        assert np.all(np.diff(row) > 0)
        assert first[i] == np.count_nonzero(row < i)
    assert 0 < first.mean() < count.mean()
    assert np.array_equal(row_first(nbr, count), first)
    # each row against an O(N^2) search at the build positions
    xb = one.engine.state.nlist.x_build.numpy()[:, :2]
    d = xb[:, None, :] - xb[None, :, :]
    d -= p.L * np.round(d / p.L)
    close = (d ** 2).sum(-1) < one.engine.state.nlist.r_list ** 2
    np.fill_diagonal(close, False)
    for i in range(n):
        assert list(nbr[:count[i], i]) == list(np.flatnonzero(close[i]))
    sa, sb = one.snapshot(), per.snapshot()
    assert np.array_equal(sa.positions, sb.positions) and np.array_equal(sa.velocities, sb.velocities)


def test_state_holding_the_list_restores_row_starts():
    """A state dict that carries the Verlet list (checkpoints written before 2026-12-13) restores it
    as it was, with the rows' j > i starts recomputed on the host: the run continues bit for bit
    (a wrong start would change the CPU step's forces)."""
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=100)
    sim = wl.Simulation(p, seed=4).run(150)
    e = sim.engine
    nl = e.state.nlist
    state = sim.state_dict()
    xb = nl.x_build.numpy()
    assert xb.shape == (p.N, 2) and state["x"].shape == (p.N, 3) and not state["x"][:, 2].any()
    # those checkpoints hold x_build, like x, as (N, 3) with z = 0
    state.update(nbr=nl.nbr.numpy().copy(), nbr_count=nl.count.numpy().copy(),
                 x_build=np.column_stack([xb, np.zeros(p.N)]), rebuild=int(e.state.rebuild.numpy()[0]))
    first = nl.first.numpy().copy()
    back = wl.Simulation.from_state_dict(state)
    assert np.array_equal(back.engine.state.nlist.first.numpy(), first)
    a, b = sim.run(200).snapshot(), back.run(200).snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def test_state_with_planar_positions_restores_the_same_run():
    """The engine holds positions as vec2; state dicts keep the (N, 3) ``x`` with z = 0 of every
    earlier checkpoint, and a state whose ``x`` is (N, 2) restores the same run bit for bit."""
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=100)
    sim = wl.Simulation(p, seed=5).run(120)
    state = sim.state_dict()
    assert state["x"].shape == (p.N, 3) and not state["x"][:, 2].any()
    planar = dict(state, x=state["x"][:, :2].copy())
    a = wl.Simulation.from_state_dict(state).run(150).snapshot()
    b = wl.Simulation.from_state_dict(planar).run(150).snapshot()
    c = sim.run(150).snapshot()
    for s in (b, c):
        assert np.array_equal(a.positions, s.positions) and np.array_equal(a.velocities, s.velocities)


def test_cpu_run_reproduces_the_stored_reference_bit_for_bit():
    """The CPU float64 trajectory stored in tests/data/cpu_float64_reference.npz (400 steps at L = 20,
    written by tests/data/make_cuda_reference.py with an earlier version of the engine) is reproduced
    bit for bit: a change of the CPU step, list build or summation order shows here.  (IEEE float64
    with no fused multiply-adds in Warp's CPU code, so the file holds on any x86-64 CPU.)"""
    import json
    from pathlib import Path

    with np.load(Path(__file__).parent / "data" / "cpu_float64_reference.npz") as z:
        p = wl.Params.from_dict(json.loads(str(z["params"])))
        snap = wl.Snapshot(z["positions0"], z["velocities0"], z["species"], p.L)
        end = wl.Simulation.from_snapshot(p, snap).run(int(z["steps"])).snapshot()
        assert np.array_equal(end.positions, z["positions"])
        assert np.array_equal(end.velocities, z["velocities"])
        assert np.array_equal(end.images, z["images"])


def test_row_first_host_twin_counts_leading_lower_entries():
    """neighbors.row_first on hand-made rows (columns): leading entries j < i among the first count."""
    from warplane.neighbors import row_first

    nbr = np.array([[1, 0, 0, 1],
                    [2, 3, 1, 2],
                    [3, 2, 3, 0]])
    count = np.array([3, 2, 3, 1])
    # i = 0: 1, 2, 3 -> 0; i = 1: 0, 3 -> 1; i = 2: 0, 1, 3 -> 2; i = 3: 1 (count 1) -> 1
    assert list(row_first(nbr, count)) == [0, 1, 2, 1]


def test_list_capacity_grows_when_crowded():
    """A list too small for the real neighbour counts overflows on its build; the build grows it to
    hold the largest count and redoes itself, so the run equals one that never overflowed."""
    import warp as wp

    p = wl.Params(L=12.0, density=1.0, V0=4.0, init_steps=0)
    snap = wl.Simulation(p, seed=1).snapshot()
    sim = wl.Simulation.from_snapshot(p, snap)
    nl = sim.engine.state.nlist
    # the largest neighbour count within r_list at the build positions, counted independently
    most = largest_neighbour_count(snap.positions, p.L, nl.r_list)
    assert most > 2
    nl.capacity = 2  # too small: the next build must overflow
    nl.nbr = wp.zeros((2, sim.engine.state.N), dtype=int, device=sim.device)
    builds0 = nl.builds
    sim.engine.state.rebuild.fill_(1)
    sim.run(10)
    assert nl.capacity >= most, (nl.capacity, most)
    assert nl.nbr.shape[0] == nl.capacity
    assert nl.builds >= builds0 + 2  # the overflowing build and its redo
    ref = wl.Simulation.from_snapshot(p, snap).run(10).snapshot()
    out = sim.snapshot()
    assert np.array_equal(out.positions, ref.positions) and np.array_equal(out.velocities, ref.velocities)


def test_list_growth_past_the_array_limit_stops_with_a_message():
    """The CUDA kernels address the list and cell arrays with 32-bit byte offsets, so a list that would
    have to grow past warplane.limits.MAX_ARRAY_BYTES stops the run with a message naming the list and
    the limit, before anything is allocated; a growth within it still goes through."""
    from warplane.kernels import ST_CELL_MAXCOUNT, ST_CELL_OVERFLOW, ST_MAXCOUNT, ST_OVERFLOW, ST_SIZE
    from warplane.limits import MAX_ARRAY_BYTES
    from warplane.neighbors import check_int_array

    sim = wl.Simulation(wl.Params(L=12.0, V0=4.0, init_steps=0), seed=1)
    nl = sim.engine.state.nlist
    n = nl.n_total
    status = np.zeros(ST_SIZE, dtype=np.int32)
    status[ST_OVERFLOW] = 1
    status[ST_MAXCOUNT] = MAX_ARRAY_BYTES // (4 * n)  # grown by 1.25 + 4: past the limit
    cap, nbr = nl.capacity, nl.nbr
    with pytest.raises(RuntimeError, match=r"neighbour list needs .* beyond the 2147483647-byte limit"):
        nl.grow(status)
    assert nl.capacity == cap and nl.nbr is nbr  # nothing changed
    status[ST_OVERFLOW] = 0
    status[ST_CELL_OVERFLOW] = 1
    status[ST_CELL_MAXCOUNT] = MAX_ARRAY_BYTES // (4 * nl.cell_count.shape[0])
    with pytest.raises(RuntimeError, match="cell list needs"):
        nl.grow(status)
    status[ST_CELL_MAXCOUNT] = nl.cell_capacity + 10
    nl.grow(status)
    assert nl.cell_members.shape == (nl.cell_count.shape[0], nl.cell_capacity)
    check_int_array("x", (MAX_ARRAY_BYTES // 4, 1))  # exactly at the limit: allowed
    with pytest.raises(RuntimeError):
        check_int_array("x", (MAX_ARRAY_BYTES // 4 + 1, 1))
    # in a run: the step at which the list had to grow, as for any run that goes bad
    import warp as wp

    sim.run(5)
    nl.capacity = 2  # the next build overflows and asks for a list past the limit (faked below)
    nl.nbr = wp.zeros((2, n), dtype=int, device=sim.device)
    real_grow = nl.grow

    def grow_past_the_limit(st):
        st = np.array(st)
        st[ST_MAXCOUNT] = MAX_ARRAY_BYTES // (4 * n)
        real_grow(st)

    nl.grow = grow_past_the_limit
    sim.engine.state.rebuild.fill_(1)
    with pytest.raises(wl.SimulationError, match=r"went bad at step 5 .*neighbour list needs"):
        sim.run(5)


def test_cell_builder_stays_inside_its_arrays_for_positions_outside_the_box():
    """On CUDA a captured block that blew up keeps stepping to its end (it is then redone or reported),
    so the in-graph cell-list build meets positions far outside [0, L): the cell indices must stay
    inside the cell arrays (an out-of-range index wrote outside them: a crash on the CPU)."""
    import warp as wp

    p = wl.Params(L=12.0, V0=4.0, init_steps=0)
    sim = wl.Simulation(p, seed=1, neighbor_builder="cells")
    nl = sim.engine.state.nlist
    x = sim.engine.state.x[0].numpy()
    x[:10, :2] = [[-1.0e5, 3.0], [2.0, -7.0e4], [-1e22, -1e22], [5e18, -5e18], [-0.5, -0.5],
                  [3.0, 1e5], [-3e3, 2.0], [7.0, -12.5], [-1e9, 1e9], [1.0, -1.0]]
    bad = wp.array(x, dtype=sim.engine.state.x[0].dtype, device="cpu")
    status = wp.zeros_like(sim.engine.state.status)
    nl.launch_build(bad, sim.engine.state.rebuild, status)
    nbr, count = nl.nbr.numpy(), nl.count.numpy()
    rows = [nbr[: min(c, nl.capacity), i] for i, c in enumerate(count)]
    assert all(np.all((r >= 0) & (r < sim.engine.state.N)) for r in rows)
    assert np.all(nl.cell_count.numpy() >= 0) and nl.cell_count.numpy().sum() == sim.engine.state.N


def _graph_stepper(sim):
    """Give ``sim`` the CUDA graph path's stepper (warplane.steppers.graphs), on the CPU."""
    from warplane.plan import Plan
    from warplane.steppers import make_stepper

    sim.engine._stepper = make_stepper(Plan("graph", graph_block=sim.engine.plan.graph_block), sim.engine.state)
    return sim.engine.stepper


def _emulated_graph_loop(sim, monkeypatch):
    """Run the graph stepper's advance on the CPU: each captured block replaced by the same launches run
    from the host (the conditional rebuild every check_every steps, nothing grown inside the block)."""
    import warp as wp

    s = sim.engine.state
    s.serial_step = False  # the full-row step kernel of the CUDA path
    g = _graph_stepper(sim)

    def graph(check_every):
        def block():
            cmds = g.commands(check_every, g.max_move())
            for k in range(g.graph_block):
                par = (s.parity + k) % 2
                if k % check_every == 0 and s.rebuild.numpy()[0]:
                    s.nlist.launch_build(s.x[par], s.rebuild, s.status)
                cmds[par].launch()
        return block

    monkeypatch.setattr(g, "graph", graph)
    monkeypatch.setattr(wp, "capture_launch", lambda graph: graph())


@pytest.mark.parametrize("case", ["list-first-build", "list-later-build", "cells-first-build"])
def test_graph_loop_redoes_a_block_whose_list_overflowed(case, monkeypatch):
    """The CUDA block loop's overflow -> grow -> redo, on the CPU (tests/test_cuda.py runs it in real
    graphs).  A block run on truncated rows blows up within ~50 steps; the block must be redone
    after the list or cells grew, not reported, and the run must equal one that never overflowed."""
    import json
    from pathlib import Path

    import warp as wp

    with np.load(Path(__file__).parent / "data" / "cpu_float64_reference.npz") as z:
        p = wl.Params.from_dict(json.loads(str(z["params"])))
        snap = wl.Snapshot(z["positions0"], z["velocities0"], z["species"], p.L)
    steps = 1200 if case == "list-later-build" else 400
    ref = wl.Simulation.from_snapshot(p, snap, neighbor_builder="cells", graph_block=100)
    _emulated_graph_loop(ref, monkeypatch)
    ref.engine.stepper.advance(steps)
    sim = wl.Simulation.from_snapshot(p, snap, neighbor_builder="cells", graph_block=100)
    _emulated_graph_loop(sim, monkeypatch)
    nl = sim.engine.state.nlist
    most = largest_neighbour_count(snap.positions, p.L, nl.r_list)
    if case == "cells-first-build":
        nl.cell_capacity = 1
        nl.cell_members = wp.zeros((nl.cell_count.shape[0], 1), dtype=int, device="cpu")
    else:
        cap = 2 if case == "list-first-build" else most  # most: the start fits, a later build does not
        nl.capacity = cap
        nl.nbr = wp.zeros((cap, sim.engine.state.N), dtype=int, device="cpu")
    sim.engine.stepper.invalidate()
    sim.engine.state.rebuild.fill_(1)
    sim.engine.stepper.advance(steps)
    assert sim.step == steps
    if case == "cells-first-build":
        assert nl.cell_capacity > 1
    else:
        assert nl.capacity > (2 if case == "list-first-build" else most) and nl.capacity >= most
    assert sim.unsafe_blocks == (0 if case == "list-later-build" else 1)  # a blown-up block is also unsafe
    a, b = sim.snapshot(), ref.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def _logged_graph_loop(sim, monkeypatch) -> list:
    """_emulated_graph_loop, and the check_every of every block it runs, in order."""
    _emulated_graph_loop(sim, monkeypatch)
    emulated, log = sim.engine.stepper.graph, []

    def graph(check_every):
        log.append(check_every)
        return emulated(check_every)

    monkeypatch.setattr(sim.engine.stepper, "graph", graph)
    return log


def _emulated_against_host_loop(p, snap, steps, monkeypatch):
    """Run ``snap`` ``steps`` steps through the emulated graph loop (blocks of 100) and through the
    host loop (a list test every step, the same full-row step kernel); assert the same state bit for
    bit; return (graph run, host run, the check_every of every emulated block)."""
    sim = wl.Simulation.from_snapshot(p, snap, graph_block=100)
    host = wl.Simulation.from_snapshot(p, snap, graph_block=100)
    host.engine.state.serial_step = False  # the full-row step kernel, as the emulated graph loop runs
    log = _logged_graph_loop(sim, monkeypatch)
    sim.engine.stepper.advance(steps)
    host.engine.stepper.advance(steps)
    assert sim.step == host.step == steps
    a, b = sim.snapshot(), host.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    return sim, host, log


def test_unsafe_graph_blocks_are_redone_as_graphs_tested_every_step(monkeypatch):
    """|v| = 25 at V0 = 0 moves 0.025 sigma a step > max_move = 0.02: the first block (tested every
    CHECK_EVERY steps) is flagged unsafe, redone from its start as a graph tested every step, and the
    UNSAFE_HOLD blocks after the redo keep that test before CHECK_EVERY is tried again; the run must
    equal the host loop (a test every step) bit for bit."""
    from warplane.steppers.graphs import CHECK_EVERY, UNSAFE_HOLD

    p = wl.Params(L=20.0, density=0.5, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=25.0, init_steps=0)
    snap = wl.Simulation(p, seed=0).snapshot()
    blocks = UNSAFE_HOLD + 3
    sim, _, log = _emulated_against_host_loop(p, snap, blocks * 100, monkeypatch)
    assert sim.engine.stepper.max_move() == pytest.approx(0.02)
    # block 1 unsafe -> redo + UNSAFE_HOLD held blocks at k = 1 -> CHECK_EVERY again (unsafe again) -> k = 1
    assert log == [CHECK_EVERY] + [1] * (UNSAFE_HOLD + 1) + [CHECK_EVERY] + [1] * 2
    assert sim.unsafe_blocks == 2


def test_a_blow_up_in_an_unsafe_graph_block_is_redone_then_reported(monkeypatch):
    """Two particles 0.4 sigma apart blow apart in the first step (a step > MAX_STEP and so also
    > max_move): the block flagged unsafe may have run on a stale list, so it is redone tested every
    step, and the error, which recurs there, is located a step at a time by the host loop: reported at
    its exact step, the first, with that step's state left."""
    from warplane.steppers.graphs import CHECK_EVERY

    p = wl.Params(L=20.0, density=0.5, V0=0.0, ax=0.0, friction_ratio=0.0, v_init=0.1, init_steps=0)
    snap = wl.Simulation(p, seed=0).snapshot()
    pos = snap.positions.copy()
    pos[1] = pos[0] + np.array([0.4, 0.0])
    sim = wl.Simulation.from_snapshot(p, wl.Snapshot(pos % p.L, snap.velocities, snap.species, p.L),
                                      graph_block=100)
    log = _logged_graph_loop(sim, monkeypatch)
    with pytest.raises(wl.SimulationError, match="at step 1 .*blew up") as err:
        sim.engine.stepper.advance(100)
    assert log == [CHECK_EVERY, 1] and sim.unsafe_blocks == 1
    assert err.value.step == 1 and sim.step == 1


def test_max_move_of_the_unchecked_steps_grows_with_the_drive():
    """max_move = max(MAX_MOVE sigma, MOVE_PER_V0 V0 dt) at the ensemble's largest V0, and the
    rebuild trigger of a block tested every CHECK_EVERY steps is skin/2 - (CHECK_EVERY - 1) max_move."""
    from warplane.steppers.graphs import CHECK_EVERY, MAX_MOVE, MOVE_PER_V0

    base = wl.Params(L=20.0, V0=4.0, ax=1.0, friction_ratio=1.0, init_steps=0)
    slow = wl.Simulation(base, seed=0)
    assert _graph_stepper(slow).max_move() == pytest.approx(MAX_MOVE)
    fast = wl.Ensemble([base, base.replace(V0=20.0), base.replace(V0=12.0)], seeds=[0, 1, 2])
    assert _graph_stepper(fast).max_move() == pytest.approx(MOVE_PER_V0 * 20.0 * base.dt)  # 0.03
    assert fast.engine.stepper.check_every() == CHECK_EVERY
    trigger = 0.5 * fast.engine.skin - (CHECK_EVERY - 1) * MOVE_PER_V0 * 20.0 * base.dt
    assert trigger > 0.1
    # a skin without room for three unchecked steps of 0.03 tests every step
    tight = wl.Simulation(base.replace(V0=20.0), seed=0, skin=0.15)
    assert _graph_stepper(tight).check_every() == 1


def test_driven_lanes_at_v0_20_keep_their_graph_blocks_and_their_trajectory(monkeypatch):
    """Lanes at V0 = 20 (a_y/a_x = 1, the gas-like corner of the diagram; ``reference.fast_lanes``):
    the fastest particles move 0.023-0.024 sigma a step over the first 300 steps.  The bound of
    0.02 sigma flagged such blocks unsafe; grown to 0.03 it lets the emulated graph blocks (a test
    every CHECK_EVERY steps) run unflagged, and the run equals the host loop (a test every step)
    bit for bit."""
    from warplane.steppers.graphs import CHECK_EVERY, MAX_MOVE

    p = wl.Params(L=20.0, V0=20.0, ax=1.0, friction_ratio=1.0, init_steps=0)
    snap = fast_lanes(p)
    assert np.hypot(*snap.velocities.T).max() * p.dt > MAX_MOVE
    sim, host, log = _emulated_against_host_loop(p, snap, 300, monkeypatch)
    assert sim.unsafe_blocks == 0 and log == [CHECK_EVERY] * 3
    assert np.hypot(*host.snapshot().velocities.T).max() * p.dt > MAX_MOVE  # still faster than the old bound at the end


# ---------------------------------------------------------------------------------- float32, lanes


def test_float32_follows_float64_for_a_short_run():
    p = wl.Params(L=10.0, V0=4.0, init_steps=0)
    snap = wl.Simulation(p, seed=2).snapshot()
    a = wl.Simulation.from_snapshot(p, snap, precision="float64").run(200).snapshot()
    b = wl.Simulation.from_snapshot(p, snap, precision="float32").run(200).snapshot()
    d = b.positions - a.positions
    d -= 10.0 * np.round(d / 10.0)
    assert np.abs(d).max() < 1e-3


@pytest.mark.slow
def test_small_system_forms_lanes():
    """L = 12, V0 = 4, a_y/a_x = 1, a_x = 5: starts mixed, ends laned and flowing.

    With a_x = 1 the drive force a_x V0 = 4 jams such small dense boxes (u_d -> 0, measured at
    L = 20); a_x = 5 flows.  A random mixture with ~12 particles per strip has
    Phi ~ sqrt(2 / (pi * 12)) ~ 0.23; measured here: 0.23 at t = 8, 0.77 at t = 68."""
    p = wl.Params(L=12.0, V0=4.0, ax=5.0, friction_ratio=1.0)
    sim = wl.Simulation(p, seed=0)
    phi0 = simple_order_parameter(sim.snapshot(), 12)
    assert phi0 < 0.35
    assert sim.order_parameter() == pytest.approx(phi0, abs=1e-12)
    sim.run(80000)
    snap = sim.snapshot()
    phi = simple_order_parameter(snap, 12)
    assert phi == pytest.approx(sim.order_parameter(), abs=1e-12)
    assert phi > 0.6, phi
    assert sim.thermo()["drift_velocity"] > 1.5  # particles flow along their drive (V0 = 4)


# ---------------------------------------------------------------------------------- errors


def test_cuda_request_without_cuda_is_a_clear_error():
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("CUDA present")
    with pytest.raises(ValueError, match="CUDA is not available"):
        wl.Simulation(wl.Params(L=10.0, init_steps=0), device="cuda:0")


def test_blow_up_stops_with_step_and_reason():
    L = 10.0
    pos = np.array([[5.0, 5.0], [5.3, 5.0], [1.0, 1.0], [8.0, 8.0]])  # r = 0.3: F ~ 5e7
    p = wl.Params(L=L, density=4 / L ** 2, V0=0.0, init_steps=0)
    sim = wl.Simulation.from_snapshot(p, snapshot_of(pos, L))
    with pytest.raises(wl.SimulationError, match="at step") as err:
        sim.run(100)
    assert 1 <= err.value.step <= 100


def test_bad_run_arguments():
    sim = wl.Simulation(wl.Params(L=10.0, init_steps=0))
    with pytest.raises(ValueError, match="steps"):
        sim.run(-1)
    with pytest.raises(ValueError, match="every"):
        sim.attach(lambda s: None, every=0)
    with pytest.raises(ValueError, match="skin"):
        wl.Simulation(wl.Params(L=10.0, init_steps=0), skin=-0.1)
    with pytest.raises(ValueError, match="precision"):
        wl.Simulation(wl.Params(L=10.0, init_steps=0), precision="float16")
    with pytest.raises(ValueError, match="seed"):
        wl.Simulation(wl.Params(L=10.0, init_steps=0), seed=-3)
    with pytest.raises(ValueError, match="too small"):
        wl.Simulation(wl.Params(L=5.0, density=0.4, potential="wca", init_steps=0), skin=1.0)


def test_attach_fires_on_multiples():
    sim = wl.Simulation(wl.Params(L=10.0, init_steps=0))
    seen = []
    sim.attach(lambda s: seen.append(s.step), every=7)
    sim.run(30)
    sim.run(5)
    assert seen == [7, 14, 21, 28, 35]


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nonfinite_velocity_stops_the_run(bad):
    sim = wl.Simulation(wl.Params(L=10.0, init_steps=0))
    vh = sim.engine.state.vh.numpy()
    vh[7, 0] = bad  # white-box: corrupt one half-step velocity
    sim.engine.state.vh.assign(vh)
    with pytest.raises(wl.SimulationError, match="NaN/inf") as err:
        sim.run(10)
    assert err.value.step == 1
