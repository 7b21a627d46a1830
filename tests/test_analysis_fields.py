"""Coarse-grained velocity field: compared with a direct per-cell loop."""

import numpy as np
import pytest

from warplane import Snapshot
from warplane.analysis import velocity_field


def _random_snapshot(N=400, L=20.0, seed=0):
    rng = np.random.default_rng(seed)
    return Snapshot(rng.uniform(0, L, (N, 2)), rng.normal(size=(N, 2)), np.repeat([1, -1], N // 2), L)


@pytest.mark.parametrize("cell_size", [2.0, 3.0, 1.0, 20.0])
def test_matches_direct_loop(cell_size):
    s = _random_snapshot()
    f = velocity_field(s, cell_size=cell_size)
    n = int(round(s.L / cell_size))
    w = s.L / n
    assert f.u.shape == f.v.shape == f.count.shape == (n, n)
    assert f.cell_size == pytest.approx(w)
    np.testing.assert_allclose(f.x, (np.arange(n) + 0.5) * w)
    np.testing.assert_allclose(f.y, (np.arange(n) + 0.5) * w)
    for j in range(n):          # rows: y cells
        for i in range(n):      # columns: x cells
            m = ((s.positions[:, 0] >= i * w) & (s.positions[:, 0] < (i + 1) * w)
                 & (s.positions[:, 1] >= j * w) & (s.positions[:, 1] < (j + 1) * w))
            assert f.count[j, i] == m.sum()
            mu = s.velocities[m].mean(axis=0) if m.any() else np.zeros(2)
            assert f.u[j, i] == pytest.approx(mu[0], abs=1e-12)
            assert f.v[j, i] == pytest.approx(mu[1], abs=1e-12)
    np.testing.assert_allclose(f.speed, np.hypot(f.u, f.v))
    assert f.count.sum() == s.N


def test_empty_cells_are_zero_and_orientation():
    L = 10.0
    # two particles in cell (x-cell 3, y-cell 1) of a 5x5 grid, moving (+1, -2) on average
    pos = np.array([[7.1, 2.5], [7.9, 3.9]])
    vel = np.array([[0.0, -1.0], [2.0, -3.0]])
    f = velocity_field(Snapshot(pos, vel, np.array([1, -1]), L), cell_size=2.0)
    assert f.count[1, 3] == 2 and f.count.sum() == 2
    assert f.u[1, 3] == pytest.approx(1.0) and f.v[1, 3] == pytest.approx(-2.0)
    mask = f.count == 0
    assert np.all(f.u[mask] == 0) and np.all(f.v[mask] == 0)


def test_positions_outside_box_are_wrapped():
    s = _random_snapshot(seed=3)
    shifted = Snapshot(s.positions + np.array([s.L, -2 * s.L]), s.velocities, s.species, s.L)
    a, b = velocity_field(s), velocity_field(shifted)
    np.testing.assert_array_equal(a.count, b.count)
    np.testing.assert_allclose(a.u, b.u)


@pytest.mark.parametrize("bad", [0.0, -1.0, 21.0, float("nan"), "2"])
def test_invalid_cell_size(bad):
    with pytest.raises(ValueError, match="cell_size"):
        velocity_field(_random_snapshot(), cell_size=bad)


def test_invalid_snapshot():
    with pytest.raises(ValueError, match="snapshot"):
        velocity_field(np.zeros((4, 2)))
