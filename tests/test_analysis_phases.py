"""Flow and phase classification: synthetic features/series/snapshots, and short real runs."""

import math

import numpy as np
import pytest

import warplane as wl
from warplane import Snapshot
from warplane.analysis import (PhaseFeatures, Profiles, Recorder, classify_features, classify_phase, drift_velocity,
                               particle_current, phase_features, random_mixture_order_parameter,
                               species_mean_velocity)
from warplane.analysis import phases as ph


def _f(**kw):
    base = dict(flow=0.5, phi=0.2, phi_std=0.02, phi_y=0.2, temperature_x=1.0, temperature_y=0.5)
    base.update(kw)
    return PhaseFeatures(**base)


def test_flow_measures():
    L = 4.0
    pos = np.array([[0.5, 0.5], [1.5, 1.5], [2.5, 2.5], [3.5, 3.5]])
    vel = np.array([[3.0, 1.0], [1.0, -1.0], [-2.0, 0.0], [0.0, 2.0]])
    s = Snapshot(pos, vel, np.array([1, 1, -1, -1]), L)
    assert drift_velocity(s) == pytest.approx((3 + 1 + 2 - 0) / 4)
    assert particle_current(s) == pytest.approx(6 / 16)
    m = species_mean_velocity(s)
    np.testing.assert_allclose(m[1], [2.0, 0.0])
    np.testing.assert_allclose(m[-1], [-1.0, 1.0])


def test_classify_synthetic_features():
    # each branch of the documented criteria, just inside and just outside its threshold
    assert classify_features(_f(flow=0.001, phi=0.1, phi_y=0.1)) == "no-flow"
    assert classify_features(_f(flow=float("nan"), phi=0.1, phi_y=0.1)) == "no-flow"      # V0 = 0
    assert classify_features(_f(flow=0.001, phi=0.05, phi_y=0.9)) == "jammed"
    # a hot box drifting at 9 % of V0 (the t = 10^4 diagram at V0 = 10, a_y/a_x = 0) flows
    assert classify_features(_f(flow=0.09, phi=0.15, phi_y=0.18, temperature_x=4.1, temperature_y=4.9)) \
        == "turbulence"
    assert classify_features(_f(flow=ph.FLOW_MIN * 0.99, phi_y=ph.PHI_ORDERED)) == "jammed"
    assert classify_features(_f(flow=ph.FLOW_MIN, phi=0.95)) == "lane"
    assert classify_features(_f(phi=ph.PHI_ORDERED * 0.99)) == "gas"                      # T_y < T_x
    assert classify_features(_f(phi=0.3, temperature_y=1.5)) == "turbulence"             # T_y >= T_x
    assert classify_features(_f(phi=0.6, phi_std=ph.PHI_FLUCTUATION)) == "turbulence"    # Fig. 5 spikes
    # with a C_yy measurement, the correlation length decides between gas and turbulence
    assert classify_features(_f(correlation_x=2.9 * 2, correlation_cell=2.0, temperature_y=5)) == "gas"
    assert classify_features(_f(correlation_x=3.0 * 2, correlation_cell=2.0)) == "turbulence"
    with pytest.raises(ValueError, match="features"):
        classify_features({"flow": 1})


def test_classify_synthetic_series():
    p = wl.Params(L=16.0, V0=5.0)
    t = np.linspace(0, 100, 201)
    n = p.N
    base = {"time": t, "kinetic_energy_x": np.full_like(t, n * 2.0), "kinetic_energy_y": np.full_like(t, n * 0.5)}
    lanes = dict(base, drift_velocity=np.full_like(t, 4.0), order_parameter=0.95 + 0.01 * np.sin(t),
                 order_parameter_y=np.full_like(t, 0.1))
    assert classify_phase(lanes, p) == "lane"
    # quasi-periodic break-up (Fig. 5): Phi jumps between ~1 and ~0
    spikes = dict(lanes, order_parameter=np.where(np.sin(t) > 0, 0.95, 0.05))
    assert classify_phase(spikes, p) == "turbulence"
    # only the steady-state window counts: lanes formed after t = 50
    late = dict(lanes, order_parameter=np.where(t < 50, 0.1, 0.95), drift_velocity=np.where(t < 50, 0.0, 4.0))
    assert classify_phase(late, p) == "lane"
    assert classify_phase(late, p, t_min=0.0) == "turbulence"   # the whole record fluctuates
    with pytest.raises(ValueError, match="t_min"):
        classify_phase(lanes, p, t_min=200.0)
    with pytest.raises(ValueError, match="series"):
        classify_phase({"time": t}, p)
    with pytest.raises(ValueError, match="params"):
        classify_phase(lanes, None)


def _flowing_snapshot(rng, L, vfield):
    N = int(L * L)
    pos = rng.uniform(0, L, (N, 2))
    s = np.where(np.arange(N) % 2 == 0, 1, -1)
    u = 3.0 * s + rng.normal(size=N)
    return Snapshot(pos, np.column_stack([u, vfield(pos, rng)]), s, L)


def test_gas_and_turbulence_from_synthetic_snapshots():
    # flowing, mixed (Phi ~ random floor); transverse velocity either white (gas) or organised in
    # counter-flowing jets of width L/2 (turbulence-like, C_yy(x, 0) first zero at L/4 = 4 cells)
    p = wl.Params(L=32.0, V0=4.0)
    rng = np.random.default_rng(0)
    white = [_flowing_snapshot(rng, p.L, lambda x, r: r.normal(size=len(x))) for _ in range(4)]
    jets = [_flowing_snapshot(rng, p.L, lambda x, r: 2 * np.cos(2 * np.pi * x[:, 0] / p.L)) for _ in range(4)]
    fw = phase_features(None, p, snapshots=white, t_min=0.0)
    fj = phase_features(None, p, snapshots=jets, t_min=0.0)
    assert fw.phi < 2 * random_mixture_order_parameter(32)
    assert fw.flow == pytest.approx(0.75, abs=0.05)
    assert fw.correlation_x < 3 * fw.correlation_cell
    assert fj.correlation_x == pytest.approx(p.L / 4, abs=0.5)
    assert classify_features(fw) == "gas"
    assert classify_features(fj) == "turbulence"


def test_transverse_velocity_correlated_over_the_whole_box_is_turbulence():
    """The branch "C_yy(x, 0) stays positive over half the box" (no first zero: correlation_x NaN with
    a measured cell): transverse velocity organised in bands along x (v = 2 cos(2 pi y / L), the same at
    every x) is correlated over every x-distance; hot and flowing as the gas snapshots above, and T_y
    < T_x, so without this branch the label would be "gas"."""
    p = wl.Params(L=32.0, V0=4.0)
    rng = np.random.default_rng(1)
    bands = [_flowing_snapshot(rng, p.L, lambda x, r: 0.7 * np.cos(2 * np.pi * x[:, 1] / p.L)
                               + 0.05 * r.normal(size=len(x))) for _ in range(4)]
    f = phase_features(None, p, snapshots=bands, t_min=0.0)
    assert math.isnan(f.correlation_x) and f.correlation_cell == pytest.approx(2.0)
    assert f.flow >= ph.FLOW_MIN and f.phi < ph.PHI_ORDERED and f.phi_std < ph.PHI_FLUCTUATION
    assert f.temperature_y < f.temperature_x      # the T_y >= T_x fallback would say "gas"
    assert classify_features(f) == "turbulence"


# --------------------------------------------------------------------------------- real runs
def _lattice_snapshot(L, species_rule, V0, seed=0):
    n = int(L)
    g = (np.arange(n) + 0.5) * L / n
    X, Y = np.meshgrid(g, g, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel()])
    pos += np.random.default_rng(seed).uniform(-0.05, 0.05, pos.shape)
    s = species_rule(pos)
    return Snapshot(pos, np.column_stack([s * V0, np.zeros(len(s))]), s, L)


def test_real_run_no_flow():
    # V0 = 0.5 < 2: the paper's randomly mixed state without macroscopic flow (L = 16, t = 10)
    p = wl.Params(L=16.0, V0=0.5, friction_ratio=1.0)
    sim = wl.Simulation(p, device="cpu", seed=0)
    rec = Recorder(sim, every=500)
    sim.run(10_000)
    f = phase_features(rec, p)
    assert classify_features(f) == "no-flow", f
    # Phi stays at the finite-size floor of a random mixture (16 particles per strip: 0.20)
    assert f.phi < 1.5 * random_mixture_order_parameter(16), f


def test_real_run_lane_with_profiles():
    # V0 = 4, a_y/a_x = 1, started from two lanes (lane formation from the random protocol takes
    # t >~ 100 in boxes this small); the lanes persist and slide: a "lane" state.  L = 16, t = 10.
    p = wl.Params(L=16.0, V0=4.0, friction_ratio=1.0)
    sim = wl.Simulation.from_snapshot(p, _lattice_snapshot(p.L, lambda x: np.where(x[:, 1] < 8, 1, -1), p.V0))
    prof = Profiles(p.L, t_min=5.0)
    rec = Recorder(sim, every=200, accumulators=[prof], snapshot_every=1000)
    sim.run(10_000)
    f = phase_features(rec, p)
    assert classify_features(f) == "lane", f
    # Fig. 3(b): mean u follows the lanes, T_A is higher at the interfaces (y ~ 0, 8) than inside
    y = prof.y
    inside = (np.abs(y - 4) < 2) | (np.abs(y - 12) < 2)
    interface = (np.abs(y - 8) < 1) | (y < 1) | (y > 15)
    assert np.all(prof.mean_u[np.abs(y - 4) < 2] > 0) and np.all(prof.mean_u[np.abs(y - 12) < 2] < 0)
    assert prof.temperature[interface].mean() > prof.temperature[inside].mean()


def test_real_run_jammed():
    # domains segregated along x (interfaces perpendicular to the drive), V0 = 3, a_y/a_x = 0.5:
    # they push against each other and stay put -- the paper's jammed state.  L = 16, t = 6.
    p = wl.Params(L=16.0, V0=3.0, friction_ratio=0.5)
    snap = _lattice_snapshot(p.L, lambda x: np.where(x[:, 0] < 8, 1, -1), 0.0)
    sim = wl.Simulation.from_snapshot(p, snap)
    rec = Recorder(sim, every=200)
    sim.run(3000)
    mid = sim.snapshot()
    sim.run(3000)
    f = phase_features(rec, p)
    assert classify_features(f) == "jammed", f
    assert f.phi_y > 0.9 and f.phi < 0.25 and abs(f.flow) < 0.02
    # no transport: over the second half (t = 3) a free particle would drift V0 t = 9 sigma along its
    # drive; jammed particles advance (mean s_i dx_i) less than a tenth of that
    end = sim.snapshot()
    dx = end.unwrapped_positions()[:, 0] - mid.unwrapped_positions()[:, 0]
    assert abs(np.mean(end.species * dx)) < 0.1 * p.V0 * 3.0, np.mean(end.species * dx)


def test_jammed_threshold_follows_the_random_mixture_floor():
    """At L = 80 a segregated no-flow box has Phi_y ~ 0.2-0.6, far above the random floor 0.089."""
    floor = random_mixture_order_parameter(80)
    assert classify_features(_f(flow=0.0, phi=0.09, phi_y=0.40, phi_random=floor)) == "jammed"
    assert classify_features(_f(flow=0.0, phi=0.09, phi_y=0.10, phi_random=floor)) == "no-flow"
    # without the floor the absolute threshold PHI_ORDERED applies
    assert classify_features(_f(flow=0.0, phi=0.09, phi_y=0.40)) == "no-flow"
    assert classify_features(_f(flow=0.0, phi=0.09, phi_y=0.60)) == "jammed"
    # the floor is filled in from the params
    p = wl.Params(L=20.0, V0=1.0, init_steps=0)
    series = {"time": np.array([0.0, 1.0]), "drift_velocity": np.zeros(2), "order_parameter": np.full(2, 0.2),
              "order_parameter_y": np.full(2, 0.2), "kinetic_energy_x": np.ones(2), "kinetic_energy_y": np.ones(2)}
    f = phase_features(series, params=p)
    assert f.phi_random == pytest.approx(random_mixture_order_parameter(20))


def test_a_run_that_jams_inside_the_window_is_labelled_by_its_end_state():
    """Lanes flow (u_d = 4, Phi = 0.9) to t = 120, then the box jams (u_d = 0, Phi = 0.1, Phi_y = 0.8):
    averaged over 100 <= t <= 300 the record still drifts, but the state it ends in is jammed."""
    p = wl.Params(L=16.0, V0=5.0)
    t = np.arange(0.0, 300.5, 0.5)
    n = p.N
    jam = t > 120
    series = {"time": t, "drift_velocity": np.where(jam, 0.0, 4.0), "order_parameter": np.where(jam, 0.1, 0.9),
              "order_parameter_y": np.where(jam, 0.8, 0.1), "kinetic_energy_x": np.where(jam, 0.0, n * 9.0),
              "kinetic_energy_y": np.where(jam, 0.0, n * 0.5)}
    stop = ph.flow_stop_time(t, series["drift_velocity"], p.V0)
    assert 120.0 < stop <= 170.0 and stop in t                           # within the 50-unit trailing window
    assert ph.steady_state_start(series, p, t_min=100.0) == stop
    assert phase_features(series, p, t_min=100.0).flow > ph.FLOW_MIN     # the window mixes the two states
    assert classify_phase(series, p, t_min=100.0) == "jammed"
    # a stop before the window leaves the window alone; no stop: t_min itself
    assert ph.steady_state_start(series, p, t_min=stop + 5.0) == stop + 5.0
    flowing = dict(series, drift_velocity=np.full_like(t, 4.0), order_parameter=np.full_like(t, 0.9),
                   order_parameter_y=np.full_like(t, 0.1))
    assert ph.steady_state_start(flowing, p, t_min=50.0) == 50.0
    assert classify_phase(flowing, p, t_min=50.0) == "lane"
    assert ph.steady_state_start(series, wl.Params(L=16.0, V0=0.0), t_min=50.0) == 50.0
    # steady_state_window: the start and the stop of one flow_stop_time (the sweeps' point files need both)
    ud = series["drift_velocity"]
    assert ph.steady_state_window(t, ud, p.V0, 100.0) == (stop, stop)
    assert ph.steady_state_window(t, ud, p.V0, stop + 5.0) == (stop + 5.0, stop)
    start, none = ph.steady_state_window(t, flowing["drift_velocity"], p.V0, 50.0)
    assert start == 50.0 and np.isnan(none)
    start, none = ph.steady_state_window(t, ud, 0.0, 50.0)
    assert start == 50.0 and np.isnan(none)


def test_flow_stop_time_of_a_run_that_jams():
    """u_d = V0 / 2 up to t = 600, then 0, sampled at integer t: the trailing mean of u_d / V0 over
    the samples in (t - w, t] is 0.5 (600 + w - t) / w for 600 < t <= 600 + w, 0 after; it is
    >= FLOW_MIN = 0.01 up to t = 600 + 0.98 w, so the stop is the next integer time."""
    assert ph.FLOW_MIN == 0.01
    t = np.arange(0.0, 1001.0)
    V0 = 4.0
    ud = np.where(t <= 600, 0.5 * V0, 0.0)
    assert ph.flow_stop_time(t, ud, V0) == 650.0
    assert ph.flow_stop_time(t, ud, V0, window=10.0) == 610.0
    assert ph.flow_stop_time(t, ud, V0, window=100.0) == 699.0
    assert math.isnan(ph.flow_stop_time(t, np.full_like(t, 0.5 * V0), V0))    # flows to the end
    assert math.isnan(ph.flow_stop_time(t, np.zeros_like(t), V0))             # never flowed
    assert math.isnan(ph.flow_stop_time(t, ud, 0.0))                          # no drive
    startup = np.where(t <= 40, 0.5 * V0, 0.0)       # flows to t = 40 only; the means that count begin
    assert math.isnan(ph.flow_stop_time(t, startup, V0, window=50.0))         # after t = 50: none flows
    assert ph.flow_stop_time(t, startup, V0, window=20.0) == 60.0             # after 20: 0.5 (60 - t) / 20
    late = np.where(t >= 900, 0.5 * V0, 0.0)                                  # starts late, flows at the end
    assert math.isnan(ph.flow_stop_time(t, late, V0))
    with pytest.raises(ValueError, match="window must be a positive time"):
        ph.flow_stop_time(t, ud, V0, window=0.0)
    with pytest.raises(ValueError, match="equal length"):
        ph.flow_stop_time(t, ud[:-1], V0)


# ------------------------------------------------------------------ disordered flow on real dynamics
def _disordered_run(V0, friction_ratio, seed):
    # L = 16, a_x = 5 (at a_x = 1 these small boxes barely flow: u_d / V0 = 0.03-0.05, near FLOW_MIN),
    # t = 10, averaged over the second half: Phi stays near the random floor 0.2 (no lanes)
    p = wl.Params(L=16.0, V0=V0, friction_ratio=friction_ratio, ax=5.0)
    sim = wl.Simulation(p, seed=seed)
    rec = Recorder(sim, every=200)
    sim.run(10_000)
    return p, rec


def test_real_run_turbulence_without_transverse_friction():
    """a_y/a_x = 0, V0 = 10: a hot disordered flow with nothing to damp the transverse motion; the
    collisions feed it from the driven x motion until T_y exceeds T_x (measured 9.3 vs 7.4 in seed 0,
    8.6 vs 7.3 in seed 1), the recorded-series criterion's sign of turbulence-like flow."""
    p, rec = _disordered_run(10.0, 0.0, seed=0)
    f = phase_features(rec, p)
    assert f.flow > 5 * ph.FLOW_MIN and f.phi < ph.PHI_ORDERED and f.phi_std < ph.PHI_FLUCTUATION, f
    assert f.temperature_y > f.temperature_x, f
    assert classify_phase(rec, p) == "turbulence"


def test_real_run_gas_when_lanes_melt():
    """a_y/a_x = 1, V0 = 20: the drive melts the lanes into a hot uniform mixture (docs/reproduction.md,
    row 9: Phi falls and T_x >> T_y beyond V0 = 10), the x motion hotter than the damped y motion
    (measured T_x = 15.8 vs T_y = 11.1 in seed 0, 20.5 vs 9.8 in seed 1): the gas-like label."""
    p, rec = _disordered_run(20.0, 1.0, seed=0)
    f = phase_features(rec, p)
    assert f.flow > 5 * ph.FLOW_MIN and f.phi < ph.PHI_ORDERED and f.phi_std < ph.PHI_FLUCTUATION, f
    assert f.temperature_x > f.temperature_y, f
    assert classify_phase(rec, p) == "gas"
