"""Strip profiles (eq. T-def): a layout with known rho_A, T_A, <u>, and a direct two-pass reference."""

import numpy as np
import pytest

from warplane import Snapshot
from warplane.analysis import Profiles, profiles

L = 10.0


def _frames(rng, noise):
    """Two frames; strip j (y in [j, j+1)) holds j+1 particles (strip 9 empty) moving at
    u = U_j +- a_j (sign alternating with the frame) plus optional noise."""
    U = np.linspace(-3, 3, 10)
    a = np.linspace(0.1, 1.0, 10)
    frames = []
    for k in range(2):
        pos, vel = [], []
        for j in range(9):
            n = j + 1
            pos.append(np.column_stack([rng.uniform(0, L, n), j + rng.uniform(0, 1, n)]))
            u = U[j] + (-1) ** k * a[j] + noise * rng.normal(size=n)
            vel.append(np.column_stack([u, noise * rng.normal(size=n)]))
        pos, vel = np.concatenate(pos), np.concatenate(vel)
        frames.append(Snapshot(pos, vel, np.where(np.arange(len(pos)) % 2 == 0, 1, -1), L, time=float(k)))
    return frames, U, a


def test_known_layout():
    frames, U, a = _frames(np.random.default_rng(0), noise=0.0)
    m = 2.0
    p = profiles(frames, mass=m)
    np.testing.assert_allclose(p.y, np.arange(10) + 0.5)
    np.testing.assert_allclose(p.density[:9], (np.arange(9) + 1) / L)
    assert p.density[9] == 0
    np.testing.assert_allclose(p.mean_u[:9], U[:9])
    np.testing.assert_allclose(p.mean_v[:9], 0.0, atol=1e-15)
    # the strip mean swings by +-a_j around its time average: T_A = (m/2) a_j^2 (eq. T-def as read here)
    np.testing.assert_allclose(p.temperature[:9], 0.5 * m * a[:9] ** 2)
    # ... while relative to the instantaneous strip mean there is no spread at all
    np.testing.assert_allclose(p.temperature_instantaneous[:9], 0.0, atol=1e-12)
    assert np.isnan(p.temperature[9]) and np.isnan(p.mean_u[9])
    np.testing.assert_allclose(p.density_plus + p.density_minus, p.density)


def test_against_two_pass_reference():
    frames, _, _ = _frames(np.random.default_rng(1), noise=0.7)
    p = Profiles(L, strip_width=1.0, mass=1.0)
    for f in frames:
        p.accumulate(f)
    for j in range(9):
        sel = [(f.positions[:, 1] >= j) & (f.positions[:, 1] < j + 1) for f in frames]
        VA = np.mean([f.velocities[s].mean(axis=0) for f, s in zip(frames, sel)], axis=0)
        TA = np.mean([np.mean(0.5 * np.sum((f.velocities[s] - VA) ** 2, axis=1)) for f, s in zip(frames, sel)])
        Ti = np.mean([np.mean(0.5 * np.sum((f.velocities[s] - f.velocities[s].mean(0)) ** 2, axis=1))
                      for f, s in zip(frames, sel)])
        assert p.mean_u[j] == pytest.approx(VA[0], abs=1e-12)
        assert p.temperature[j] == pytest.approx(TA, rel=1e-10)
        assert p.temperature_instantaneous[j] == pytest.approx(Ti, rel=1e-10)


def test_window_and_strip_width():
    frames, _, _ = _frames(np.random.default_rng(2), noise=0.0)
    p = Profiles(L, strip_width=2.5, t_min=0.5)          # 4 strips; only the frame at t = 1
    assert [p.accumulate(f) for f in frames] == [False, True]
    assert p.n_frames == 1 and p.n_strips == 4 and p.strip_width == 2.5
    assert p.density.sum() * p.strip_width * L == pytest.approx(frames[1].N)


def test_invalid_inputs():
    with pytest.raises(ValueError, match="strip_width"):
        Profiles(L, strip_width=0.0)
    with pytest.raises(ValueError, match="mass"):
        Profiles(L, mass=-1.0)
    with pytest.raises(ValueError, match="t_max"):
        Profiles(L, t_min=2.0, t_max=1.0)
    frames, _, _ = _frames(np.random.default_rng(3), noise=0.0)
    with pytest.raises(ValueError, match="L"):
        Profiles(12.0).accumulate(frames[0])
    with pytest.raises(ValueError, match="no frames"):
        Profiles(L).density
    with pytest.raises(ValueError, match="snapshots"):
        profiles([])


def test_from_arrays_of_stored_profiles_gives_the_same_results():
    """Profiles.from_arrays of an accumulated Profiles' as_dict(): the same arrays from every stored
    property, and as_dict() back."""
    frames, _, _ = _frames(np.random.default_rng(4), noise=0.5)
    p = profiles(frames)
    s = Profiles.from_arrays(L=L, n_frames=p.n_frames, **p.as_dict())
    assert (s.L, s.n_strips, s.strip_width, s.n_frames) == (p.L, p.n_strips, p.strip_width, 2)
    for name in ("y", "density", "temperature", "mean_u", "mean_v", "mean_velocity", "density_plus",
                 "density_minus"):
        np.testing.assert_array_equal(getattr(s, name), getattr(p, name), err_msg=name)
    assert s.as_dict().keys() == p.as_dict().keys()
    for k, v in s.as_dict().items():
        np.testing.assert_array_equal(v, p.as_dict()[k], err_msg=k)
    # the four arrays a figure needs are enough
    few = Profiles.from_arrays(L=L, density=p.density, temperature=p.temperature, mean_u=p.mean_u)
    assert sorted(few.as_dict()) == ["density", "mean_u", "temperature", "y"] and few.n_frames is None
    np.testing.assert_array_equal(few.y, p.y)


def test_from_arrays_refuses_what_it_does_not_hold_and_bad_arrays():
    frames, _, _ = _frames(np.random.default_rng(5), noise=0.0)
    p = profiles(frames)
    s = Profiles.from_arrays(L=L, density=p.density, temperature=p.temperature, mean_u=p.mean_u)
    with pytest.raises(ValueError, match=r"accumulate\(\).*from_arrays"):
        s.accumulate(frames[0])
    for name in ("temperature_components", "temperature_instantaneous"):
        with pytest.raises(ValueError, match=f"{name} is not available.*no sums"):
            getattr(s, name)
    for name, needs in (("mean_v", "mean_v"), ("mean_velocity", "mean_v"), ("density_plus", "density_plus")):
        with pytest.raises(ValueError, match=f"{needs} is not available.*without {needs}"):
            getattr(s, name)
    good = {"L": L, "density": p.density, "temperature": p.temperature, "mean_u": p.mean_u}
    with pytest.raises(ValueError, match="L must be"):
        Profiles.from_arrays(**{**good, "L": 0.0})
    with pytest.raises(ValueError, match="density must be a 1-D"):
        Profiles.from_arrays(**{**good, "density": p.density[None, :]})
    with pytest.raises(ValueError, match=r"temperature must have one value per strip, shape \(10,\)"):
        Profiles.from_arrays(**{**good, "temperature": p.temperature[:-1]})
    with pytest.raises(ValueError, match="mean_u must be finite or NaN"):
        Profiles.from_arrays(**{**good, "mean_u": np.full(10, np.inf)})
    with pytest.raises(ValueError, match="density_minus must be finite and >= 0"):
        Profiles.from_arrays(**good, density_minus=-p.density)
    with pytest.raises(ValueError, match="y must be the 10 strip centres"):
        Profiles.from_arrays(**good, y=p.y + 0.1)
    with pytest.raises(ValueError, match="n_frames"):
        Profiles.from_arrays(**good, n_frames=-1)
