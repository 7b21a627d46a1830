"""Order parameter Phi (eq. def-phi): known configurations, random mixtures, the device reduction."""

import math

import numpy as np
import pytest

import warplane as wl
from warplane import Snapshot
from warplane.analysis import order_parameter, random_mixture_order_parameter, strip_composition
from warplane.analysis.order import OrderParameter, order_parameter_series, time_average


def _lattice(L):
    g = (np.arange(int(L)) + 0.5)
    X, Y = np.meshgrid(g, g, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def _snap(pos, species, L):
    return Snapshot(pos, np.zeros_like(pos), species, L)


def test_perfect_lanes_and_jammed_domains():
    L = 20.0
    pos = _lattice(L)
    lanes = np.where((pos[:, 1] // 5) % 2 == 0, 1, -1)   # four lanes along x
    s = _snap(pos, lanes, L)
    assert order_parameter(s) == pytest.approx(1.0)
    assert order_parameter(s, axis="y") == pytest.approx(0.0)
    jam = np.where(pos[:, 0] < L / 2, 1, -1)            # domains with interfaces perpendicular to x
    s = _snap(pos, jam, L)
    assert order_parameter(s) == pytest.approx(0.0)
    assert order_parameter(s, axis="y") == pytest.approx(1.0)


def test_strip_composition_and_empty_strips():
    L = 10.0
    # only strips y in [2,3) (2 plus, 1 minus) and [7,8) (1 plus) are occupied
    pos = np.array([[1.0, 2.2], [5.0, 2.9], [3.0, 2.5], [4.0, 7.5]])
    s = _snap(pos, np.array([1, 1, -1, 1]), L)
    plus, minus = strip_composition(s)
    assert plus.shape == (10,) and plus[2] == 2 and minus[2] == 1 and plus[7] == 1
    assert order_parameter(s) == pytest.approx((1 / 3 + 1.0) / 2)   # empty strips left out
    # strip width 2.5 -> 4 strips
    plus, minus = strip_composition(s, strip_width=2.5)
    assert plus.tolist() == [1, 1, 0, 1] and minus.tolist() == [0, 1, 0, 0]


def test_random_mixture_expectation_formula():
    # exact binomial mean of |2k - n| / n, checked by brute force and against sqrt(2/(pi n))
    for n in (1, 2, 5, 20):
        k = np.arange(n + 1)
        p = np.array([math.comb(n, i) for i in k]) / 2.0 ** n
        assert random_mixture_order_parameter(n) == pytest.approx(np.sum(p * np.abs(2 * k - n)) / n)
    for n in (80, 400):
        asym = math.sqrt(2 / (math.pi * n))
        assert random_mixture_order_parameter(n) == pytest.approx(asym, rel=1.0 / n)
    with pytest.raises(ValueError, match="particles_per_strip"):
        random_mixture_order_parameter(0)


def test_random_mixture_near_finite_size_floor():
    # 20 x 20 lattice: each unit strip holds exactly 20 particles; iid random labels
    L = 20.0
    pos = _lattice(L)
    rng = np.random.default_rng(1)
    phis = np.array([order_parameter(_snap(pos, rng.choice([-1, 1], size=len(pos)), L)) for _ in range(300)])
    expected = random_mixture_order_parameter(20)
    err = phis.std(ddof=1) / math.sqrt(len(phis))
    assert abs(phis.mean() - expected) < 4 * err
    assert expected == pytest.approx(math.sqrt(2 / (20 * math.pi)), rel=0.05)


def test_wrapping_and_invalid_inputs():
    L = 10.0
    pos = _lattice(L)
    sp = np.where(pos[:, 1] < 5, 1, -1)
    assert order_parameter(_snap(pos + [3 * L, -L], sp, L)) == pytest.approx(1.0)
    s = _snap(pos, sp, L)
    with pytest.raises(ValueError, match="axis"):
        order_parameter(s, axis="z")
    for bad in (0.0, -1.0, 11.0):
        with pytest.raises(ValueError, match="strip_width"):
            order_parameter(s, strip_width=bad)


def test_time_series_helpers():
    t = np.arange(10.0)
    assert time_average(t, t, t_min=5) == pytest.approx(7.0)
    with pytest.raises(ValueError, match="window"):
        time_average(t, t, t_min=20)
    ts, phi = order_parameter_series({"time": t, "order_parameter": t / 10, "order_parameter_y": t})
    np.testing.assert_allclose(phi, t / 10)
    with pytest.raises(ValueError, match="order_parameter_y"):
        order_parameter_series({"time": t}, axis="y")


def test_agrees_with_device_reduction():
    p = wl.Params(L=14.0, V0=4.0, friction_ratio=1.0, init_steps=200)
    sim = wl.Simulation(p, device="cpu", seed=2)
    op = OrderParameter()
    phis, phis_y = [], []
    for _ in range(3):
        sim.run(300)
        snap = sim.snapshot()
        op.accumulate(snap)
        th = sim.thermo()
        phis.append(sim.order_parameter("x"))
        phis_y.append(sim.order_parameter("y"))
        assert order_parameter(snap) == pytest.approx(sim.order_parameter("x"), abs=1e-12)
        assert order_parameter(snap, axis="y") == pytest.approx(sim.order_parameter("y"), abs=1e-12)
        assert th["order_parameter"] == pytest.approx(order_parameter(snap), abs=1e-12)
        assert th["order_parameter_y"] == pytest.approx(order_parameter(snap, "y"), abs=1e-12)
    np.testing.assert_allclose(op.time, [0.3, 0.6, 0.9])
    # the plain mean over a window, against the device Phi of the samples inside it (t = 0.6, 0.9)
    assert op.mean(t_min=0.5) == pytest.approx(0.5 * (phis[1] + phis[2]), abs=1e-12)
    assert op.mean(t_max=0.3) == pytest.approx(phis[0], abs=1e-12)
    assert op.mean(axis="y") == pytest.approx(np.mean(phis_y), abs=1e-12)
