"""Energy balance (eq. ene) along real runs: dE/dt = W' - Q'_hk - Q'_ex, to the integrator's order."""

import numpy as np
import pytest

import warplane as wl
from warplane.analysis import EnergyBalance, energy_balance, energy_rates, pair_potential_energy

# small system, float64 on CPU, a_y != a_x so that both friction terms are distinct; the record
# starts 0.3 time units after the drive is switched on, while u_d is large and E changes fast
P = wl.Params(L=10.0, V0=4.0, friction_ratio=0.5, init_steps=500)
T = 1.0


@pytest.fixture(scope="module")
def start():
    sim = wl.Simulation(P, device="cpu", seed=1)
    sim.run(300)
    return sim.snapshot()


def _run(start, dt, every=1, snapshots=False):
    p = P.replace(dt=dt)
    sim = wl.Simulation.from_snapshot(p, start, device="cpu")
    rows, force2, snaps = [], [], []

    def record(s):
        rows.append(s.thermo())
        force2.append(float(np.sum(s.forces() ** 2)))
        if snapshots:
            snaps.append(s.snapshot())

    record(sim)
    sim.attach(record, every=every)
    sim.run(int(round(T / dt)))
    series = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    return p, series, np.array(force2), snaps


@pytest.fixture(scope="module")
def runs(start):
    return {dt: _run(start, dt) for dt in (0.001, 0.0005)}


def _verlet_tolerance(p, force2):
    # Velocity Verlet (with the trapezoidal friction of warplane.kernels) changes E per step by the
    # trapezoid of the rates plus (dt^2 / 8m) [sum|F_{n+1}|^2 - sum|F_n|^2] + O(dt^3): the scale of
    # the scheme's energy error is (dt^2 / 8m) max_t sum_i |F_i|^2 (the shadow-energy term).  It is the
    # size of the leading term, not a strict bound; measured residuals are <= 0.2 of it here, and the
    # dt -> dt/2 test below checks that the residual is indeed of second order.
    return p.dt ** 2 / (8 * p.mass) * force2.max()


def _trap(t, f):
    return float(np.sum(0.5 * np.diff(t) * (f[1:] + f[:-1])))


def test_balance_holds_to_second_order_in_dt(runs):
    res = {}
    for dt, (p, series, force2, _) in runs.items():
        eb = energy_balance(series, p)
        tol = _verlet_tolerance(p, force2) + eb.quadrature_error_bound()
        R = eb.residual
        assert abs(R) < tol, (dt, R, tol)
        res[dt] = R
        # the same balance with one term dropped fails (residuals R - int X or R + int W):
        t = eb.time
        assert abs(R - _trap(t, eb.housekeeping_rate)) > tol       # without Q'_hk = N a_x u_d^2
        assert abs(R - _trap(t, eb.excess_rate_y)) > tol           # without a_y sum v_i^2
        assert abs(R - _trap(t, eb.excess_rate_x)) > tol           # without a_x sum (delta u_i)^2
        assert abs(R + _trap(t, eb.work_rate)) > tol               # without W'
    # halving dt divides the residual by ~4 (second order); with a dropped term both residuals
    # would be that term's integral, ~ the same at both dt (ratio ~ 1)
    ratio = res[0.001] / res[0.0005]
    assert 2.5 < ratio < 6.5, res


def test_finite_difference_rate_in_windows(runs):
    # over each window of 0.1 time units: finite-difference dE/dt = window mean of W' - Q'
    p, series, force2, _ = runs[0.001]
    eb = energy_balance(series, p)
    _, dedt, supply = eb.energy_rate()
    nw = int(round(0.1 / p.dt))
    for w in range(len(dedt) // nw):
        sl = slice(w * nw, (w + 1) * nw)
        tol = _verlet_tolerance(p, force2[w * nw:(w + 1) * nw + 1]) / (nw * p.dt)
        assert abs(dedt[sl].mean() - supply[sl].mean()) < tol, w


def test_sampled_every_few_steps(start):
    p, series, force2, snaps = _run(start, 0.001, every=5, snapshots=True)
    eb = energy_balance(series, p)
    tol = _verlet_tolerance(p, force2) + eb.quadrature_error_bound()
    assert abs(eb.residual) < tol
    assert abs(eb.residual - _trap(eb.time, eb.housekeeping_rate)) > tol
    # the snapshot route (per-particle delta u_i, numpy pair energy) gives the same series
    eb2 = energy_balance(snaps, p)
    np.testing.assert_allclose(eb2.energy, eb.energy, rtol=1e-10)
    np.testing.assert_allclose(eb2.excess_rate_x, eb.excess_rate_x, rtol=1e-8)
    np.testing.assert_allclose(eb2.excess_rate_y, eb.excess_rate_y, rtol=1e-10)
    np.testing.assert_allclose(eb2.work_rate, eb.work_rate, rtol=1e-10)


def test_rates_of_one_snapshot(start):
    r = energy_rates(start, P)
    # eq. ene's right-hand side equals the exact sum_i [a_x s_i V0 u_i - a_x u_i^2 - a_y v_i^2]
    assert r["work_rate"] - r["housekeeping_rate"] - r["excess_rate"] == pytest.approx(r["energy_rate"], rel=1e-12)
    sim = wl.Simulation.from_snapshot(P, start)
    assert pair_potential_energy(start, P) == pytest.approx(sim.potential_energy(), rel=1e-12)
    assert r["kinetic_energy"] == pytest.approx(sim.kinetic_energy(), rel=1e-12)


def test_invalid_inputs(start):
    with pytest.raises(ValueError, match="params"):
        energy_rates(start, object())
    with pytest.raises(ValueError, match="missing"):
        energy_balance({"time": [0.0, 1.0]}, P)
    with pytest.raises(ValueError, match="increasing"):
        energy_balance([start, start], P)
    with pytest.raises(ValueError, match="potential_energy"):
        energy_balance([start], P, potential_energy=[1.0, 2.0])
    assert isinstance(energy_balance([start], P, potential_energy=[0.0]), EnergyBalance)
