"""C_yy (eq. correlation): plane wave (analytic cosine), white field (delta), direct-sum reference."""

import math

import numpy as np
import pytest

from warplane import Snapshot
from warplane.analysis import VelocityCorrelation, first_zero_crossing, velocity_field


def _one_per_cell(L, v_of_xy):
    g = np.arange(int(L)) + 0.5
    X, Y = np.meshgrid(g, g, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel()])
    vel = np.column_stack([np.zeros(len(pos)), v_of_xy(pos[:, 0], pos[:, 1])])
    return Snapshot(pos, vel, np.where(np.arange(len(pos)) % 2 == 0, 1, -1), L)


@pytest.mark.parametrize("L, lam", [(20.0, 20.0), (18.0, 18.0), (24.0, 8.0)])
def test_plane_wave_gives_cosine(L, lam):
    c = VelocityCorrelation(cell_size=1.0)
    c.accumulate(_one_per_cell(L, lambda x, y: np.cos(2 * np.pi * x / lam)))
    np.testing.assert_allclose(c.along_x, np.cos(2 * np.pi * c.lags / lam), atol=1e-12)
    np.testing.assert_allclose(c.along_y, 1.0, atol=1e-12)      # no variation along y
    assert c.first_zero_x == pytest.approx(lam / 4, abs=1e-9)   # quarter wavelength (exact by symmetry)
    assert math.isnan(c.first_zero_y)
    # the centred map: origin at [n//2, n//2], rows are y lags
    n = c.n
    assert c.map[n // 2, n // 2] == pytest.approx(1.0)
    np.testing.assert_allclose(c.map[n // 2], np.cos(2 * np.pi * c.x / lam), atol=1e-12)
    assert c.x[n // 2] == 0.0


def test_matches_direct_sum():
    rng = np.random.default_rng(4)
    L, N = 12.0, 300
    snaps = [Snapshot(rng.uniform(0, L, (N, 2)), rng.normal(size=(N, 2)), np.repeat([1, -1], N // 2), L)
             for _ in range(2)]
    c = VelocityCorrelation(cell_size=2.0)
    num, den = np.zeros((6, 6)), 0.0
    for s in snaps:
        c.accumulate(s)
        v = velocity_field(s, 2.0).v
        for dj in range(6):
            for di in range(6):
                num[dj, di] += np.mean(v * np.roll(np.roll(v, -dj, axis=0), -di, axis=1))
        den += np.mean(v * v)
    np.testing.assert_allclose(c.map_origin_first, num / den, atol=1e-12)


def test_white_field_is_a_delta():
    rng = np.random.default_rng(5)
    L, N, frames = 40.0, 3200, 20
    c = VelocityCorrelation(cell_size=1.0)
    for _ in range(frames):
        s = Snapshot(rng.uniform(0, L, (N, 2)), rng.normal(size=(N, 2)), np.repeat([1, -1], N // 2), L)
        c.accumulate(s)
    m = c.map_origin_first
    off = np.delete(m.ravel(), 0)
    # independent cells: each off-origin value has standard deviation ~ 1/sqrt(cells * frames)
    sd = 1.0 / math.sqrt(c.n ** 2 * frames)
    assert m[0, 0] == pytest.approx(1.0)
    assert abs(off.mean()) < 5 * sd / math.sqrt(off.size / 2)
    assert 0.8 * sd < off.std() < 1.25 * sd
    assert np.abs(off).max() < 6 * sd


def test_first_zero_crossing_and_invalid_inputs():
    assert first_zero_crossing([0, 1, 2, 3], [1.0, 0.5, -0.5, -1]) == pytest.approx(1.5)
    assert math.isnan(first_zero_crossing([0, 1, 2], [1.0, 0.5, 0.1]))
    with pytest.raises(ValueError, match="cell_size"):
        VelocityCorrelation(cell_size=0)
    with pytest.raises(ValueError, match="no frames"):
        VelocityCorrelation().along_x
    c = VelocityCorrelation(cell_size=1.0)
    c.accumulate(_one_per_cell(10.0, lambda x, y: np.sin(x)))
    with pytest.raises(ValueError, match="L"):
        c.accumulate(_one_per_cell(12.0, lambda x, y: np.sin(x)))
    z = VelocityCorrelation(cell_size=1.0).accumulate(_one_per_cell(10.0, lambda x, y: 0 * x))
    with pytest.raises(ValueError, match="zero"):
        z.map
    # zero_crossings: the given stand-in for a static box, the real zeros otherwise
    assert z.zero_crossings() == (0.0, 0.0, 1.0)
    xc, yc, cell = z.zero_crossings(still=float("nan"))
    assert math.isnan(xc) and math.isnan(yc) and cell == 1.0
    assert c.zero_crossings()[0] == c.first_zero_x and c.zero_crossings()[2] == c.dx
    with pytest.raises(ValueError, match="no frames"):
        VelocityCorrelation().zero_crossings()


def test_state_dict_round_trip_continues_the_average():
    """state_dict / from_state_dict (used by sweep checkpoints): accumulating the rest of the frames
    into the restored object gives the same C_yy as accumulating all of them in one."""
    rng = np.random.default_rng(3)
    frames = [Snapshot(rng.uniform(0, 12.0, (144, 2)), rng.normal(size=(144, 2)), np.repeat([1, -1], 72), 12.0)
              for _ in range(4)]
    whole = VelocityCorrelation(cell_size=2.0)
    part = VelocityCorrelation(cell_size=2.0)
    for f in frames:
        whole.accumulate(f)
    empty = VelocityCorrelation.from_state_dict(part.state_dict())
    assert empty.n_frames == 0 and empty.cell_size == 2.0
    for f in frames[:2]:
        part.accumulate(f)
    restored = VelocityCorrelation.from_state_dict(part.state_dict())
    for f in frames[2:]:
        restored.accumulate(f)
    assert restored.n_frames == 4
    assert np.array_equal(restored.map, whole.map) and restored.first_zero_x == whole.first_zero_x


@pytest.mark.parametrize("L, cell", [(24.0, 2.0), (10.0, 2.0)])      # n = 12 (even) and 5 (odd)
def test_from_map_of_an_accumulated_map_gives_the_same_results(L, cell):
    """A stored map (VelocityCorrelation.map) wrapped by from_map: the same map, profiles along x and y,
    lags and first zeros as the accumulated correlation it came from."""
    rng = np.random.default_rng(6)
    N = int(L * L)
    c = VelocityCorrelation(cell_size=cell)
    for _ in range(3):
        pos = rng.uniform(0, L, (N, 2))
        v = np.cos(2 * np.pi * pos[:, 0] / L) * np.cos(2 * np.pi * pos[:, 1] / L) + 0.3 * rng.normal(size=N)
        c.accumulate(Snapshot(pos, np.column_stack([rng.normal(size=N), v]), np.repeat([1, -1], N // 2)[:N], L))
    s = VelocityCorrelation.from_map(c.map, c.dx, n_frames=c.n_frames)
    assert s.n == c.n and s.n_frames == 3 and s.cell_size == c.dx
    assert s.L == pytest.approx(c.L, rel=1e-15) and s.dx == pytest.approx(c.dx, rel=1e-15)
    np.testing.assert_array_equal(s.map, c.map)
    np.testing.assert_array_equal(s.map_origin_first, c.map_origin_first)
    np.testing.assert_array_equal(s.along_x, c.along_x)
    np.testing.assert_array_equal(s.along_y, c.along_y)
    np.testing.assert_allclose(s.lags, c.lags, rtol=1e-15)
    np.testing.assert_allclose(s.x, c.x, rtol=1e-15)
    assert math.isfinite(c.first_zero_x) and math.isfinite(c.first_zero_y)
    assert s.first_zero_x == pytest.approx(c.first_zero_x, rel=1e-14)
    assert s.first_zero_y == pytest.approx(c.first_zero_y, rel=1e-14)
    assert s.zero_crossings() == pytest.approx(c.zero_crossings(), rel=1e-14)
    assert VelocityCorrelation.from_map(c.map, c.dx).n_frames is None      # unknown unless given


def test_from_map_refuses_accumulating_and_bad_maps():
    m = VelocityCorrelation(cell_size=1.0).accumulate(_one_per_cell(10.0, lambda x, y: np.sin(x))).map
    s = VelocityCorrelation.from_map(m, 1.0)
    with pytest.raises(ValueError, match=r"accumulate\(\).*from_map"):
        s.accumulate(_one_per_cell(10.0, lambda x, y: np.sin(x)))
    with pytest.raises(ValueError, match=r"state_dict\(\).*from_map"):
        s.state_dict()
    with pytest.raises(ValueError, match="cmap must be a square"):
        VelocityCorrelation.from_map(m[:, :-1], 1.0)
    with pytest.raises(ValueError, match="cmap must be a square"):
        VelocityCorrelation.from_map(m[0], 1.0)
    with pytest.raises(ValueError, match="cmap must be finite"):
        VelocityCorrelation.from_map(np.where(m > 0.9, np.nan, m), 1.0)
    with pytest.raises(ValueError, match=r"cmap must be normalised at the origin.*2\.0"):
        VelocityCorrelation.from_map(2.0 * m, 1.0)
    with pytest.raises(ValueError, match="dx"):
        VelocityCorrelation.from_map(m, 0.0)
    with pytest.raises(ValueError, match="n_frames"):
        VelocityCorrelation.from_map(m, 1.0, n_frames=0)
