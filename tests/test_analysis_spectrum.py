"""Velocity spectrum S(k) (warplane.analysis.spectrum): analytic cases and a direct-sum reference.

* independent velocities of zero mean: S(k) = 1 at every k != 0, null error 1/sqrt(modes/2 x frames);
* a single mode v_y = A sin(2 pi m x / L) on a square lattice: S = N/2 exactly at k = (+-2 pi m / L, 0)
  and 0 at every other k below the lattice's aliases (lattice sums of exp(i k . r) vanish);
* |v(k)|^2 equals the O(N K) double loop over particles and modes;
* the same physics in two box sizes gives the same band value at fixed wavelengths.
"""

import math

import numpy as np
import pytest

from warplane import Snapshot
from warplane.analysis import VelocitySpectrum, velocity_spectrum
from warplane.analysis.spectrum import mode_power


def _gas(rng, L, rho=1.0):
    N = 2 * int(round(rho * L * L / 2))
    pos = rng.uniform(0.0, L, (N, 2))
    vel = rng.normal(size=(N, 2))
    return Snapshot(pos, vel, np.repeat([1, -1], N // 2), L)


def _lattice(n, a, vy_of_x):
    g = (np.arange(n) + 0.5) * a
    X, Y = np.meshgrid(g, g, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel()])
    vel = np.column_stack([np.zeros(n * n), vy_of_x(pos[:, 0])])
    return Snapshot(pos, vel, np.repeat([1, -1], n * n // 2), n * a)


def test_mode_power_equals_the_direct_double_loop():
    rng = np.random.default_rng(0)
    L, N, n_max = 7.0, 37, 3
    x = rng.uniform(0, L, (N, 2))
    v = rng.normal(size=N)
    P = mode_power(x, v, L, n_max)
    for a in range(-n_max, n_max + 1):
        for b in range(-n_max, n_max + 1):
            kx, ky = 2 * math.pi * a / L, 2 * math.pi * b / L
            re = sum(v[i] * math.cos(kx * x[i, 0] + ky * x[i, 1]) for i in range(N))
            im = sum(v[i] * math.sin(kx * x[i, 0] + ky * x[i, 1]) for i in range(N))
            assert P[a + n_max, b + n_max] == pytest.approx(re * re + im * im, rel=1e-10, abs=1e-10)


def test_independent_velocities_give_one_at_every_k():
    rng = np.random.default_rng(1)
    s = velocity_spectrum([_gas(rng, 24.0) for _ in range(8)], wavelength_min=1.5)
    z = (s.shell_spectrum - 1.0) / s.shell_null_error
    assert np.all(np.abs(z) < 4.5), z
    # chi^2 of the shells against the null: mean z^2 ~ 1
    assert 0.5 < np.mean(z * z) < 1.6
    mean, err, count = s.band(1.5, 12.0)
    assert abs(mean - 1.0) < 4 * err and count > 100
    # equipartition: each mode of a gas holds <v^2> / 2N of kinetic energy per particle, E(k) dk = that
    # times the shell's modes (the velocities have unit variance)
    per_mode = s.energy_spectrum * (2 * np.pi / s.L) / s.shell_modes * s.n_particles
    np.testing.assert_allclose(per_mode, 0.5, atol=4.5 * 0.5 * s.shell_null_error.max())
    assert abs(np.average(per_mode, weights=s.shell_modes) - 0.5) < 0.02


def test_null_error_matches_the_spread_over_realizations():
    rng = np.random.default_rng(2)
    vals, errs = [], []
    for _ in range(200):
        m, e, _ = velocity_spectrum([_gas(rng, 10.0)], wavelength_min=2.0).band(2.0, 5.0)
        vals.append(m)
        errs.append(e)
    assert abs(np.mean(vals) - 1.0) < 4 * np.std(vals) / math.sqrt(len(vals))
    assert np.std(vals) == pytest.approx(np.mean(errs), rel=0.2)


def test_a_single_mode_on_a_lattice_is_exactly_n_over_2_at_its_k():
    n, a, m, A = 16, 1.0, 2, 0.7
    L = n * a
    snap = _lattice(n, a, lambda x: A * np.sin(2 * np.pi * m * x / L))
    s = VelocitySpectrum(wavelength_min=2.5).accumulate(snap)      # n_max = 6 < n / 2: no aliases
    S = s.mode_spectrum
    c = s.n_max
    N = n * n
    for sign in (1, -1):
        assert S[c + sign * m, c] == pytest.approx(N / 2.0, rel=1e-9)
    rest = S.copy()
    rest[c + m, c] = rest[c - m, c] = 0.0
    assert np.max(np.abs(rest)) < 1e-18 * N
    # shells: all of it in shell m, whose mean is the two modes' N/2 over the shell's mode count
    assert s.shell_spectrum[m - 1] == pytest.approx(2 * (N / 2.0) / s.shell_modes[m - 1], rel=1e-9)
    assert np.all(s.shell_spectrum[np.arange(len(s.k)) != m - 1] < 1e-15)
    # E(k): the mode's whole kinetic energy per particle A^2 / 4 in one shell of width 2 pi / L
    assert s.energy_spectrum[m - 1] * (2 * np.pi / L) == pytest.approx(A * A / 4.0, rel=1e-9)


def test_flow_plus_noise_is_box_independent_at_fixed_wavelengths():
    """v_y = sin(2 pi x / 8) + noise (variance 1/4) on square lattices of spacing 1 at L = 16 and 32: the
    wavelengths 1.5-3 sigma (below the lattice's aliases of the flow at |k| >= 2 pi - 2 pi / 8) hold
    only the noise, its share 0.25 / 0.75 of <v^2>, at both L; the band of 7-9 sigma holds the flow."""
    rng = np.random.default_rng(3)
    out = {}
    for n in (16, 32):
        frames = []
        for _ in range(4):
            f = _lattice(n, 1.0, lambda x: np.sin(2 * np.pi * x / 8.0))
            v = f.velocities.copy()
            v[:, 1] += 0.5 * rng.normal(size=len(v))
            frames.append(Snapshot(f.positions, v, f.species, f.L))
        s = velocity_spectrum(frames, wavelength_min=1.0)
        out[n], err, _ = s.band(1.5, 3.0)
        assert out[n] == pytest.approx(0.25 / 0.75, abs=4 * err / 3)
        assert s.band(7.0, 9.0)[0] > 10.0
    assert out[16] == pytest.approx(out[32], abs=0.03)


def test_random_positions_add_their_own_noise():
    """The same smooth flow with no velocity noise on Poisson positions: S = 1 off the flow's k (the
    positions' structure factor is 1), where the lattice gives 0 -- the caveat of the module docstring."""
    rng = np.random.default_rng(7)
    L = 16.0
    pos = rng.uniform(0, L, (256, 2))
    vel = np.column_stack([np.zeros(256), np.sin(2 * np.pi * pos[:, 0] / 8.0)])
    s = velocity_spectrum([Snapshot(pos, vel, np.repeat([1, -1], 128), L)], wavelength_min=1.0)
    mean, err, _ = s.band(1.5, 3.0)
    assert abs(mean - 1.0) < 5 * err
    lat = velocity_spectrum([_lattice(16, 1.0, lambda x: np.sin(2 * np.pi * x / 8.0))], wavelength_min=1.0)
    assert lat.band(1.5, 3.0)[0] < 1e-20


def test_species_mean_is_subtracted_per_frame():
    rng = np.random.default_rng(4)
    f = _gas(rng, 12.0)
    v = f.velocities.copy()
    v[:, 0] += 3.0 * f.species                  # an opposite drift of the species
    drift = Snapshot(f.positions, v, f.species, 12.0)
    plain = VelocitySpectrum(component="x", wavelength_min=2.0).accumulate(drift)
    sub = VelocitySpectrum(component="x", wavelength_min=2.0, subtract_species_mean=True).accumulate(drift)
    ref = VelocitySpectrum(component="x", wavelength_min=2.0, subtract_species_mean=True).accumulate(f)
    assert not np.allclose(plain.mode_spectrum, ref.mode_spectrum)
    np.testing.assert_allclose(sub.mode_spectrum, ref.mode_spectrum, rtol=1e-12, atol=1e-20)


def test_bad_input_names_the_parameter():
    rng = np.random.default_rng(5)
    f = _gas(rng, 8.0)
    with pytest.raises(ValueError, match="wavelength_min"):
        VelocitySpectrum(wavelength_min=0.0)
    with pytest.raises(ValueError, match="wavelength_min"):
        VelocitySpectrum(wavelength_min=5.0).accumulate(f)
    with pytest.raises(ValueError, match="component"):
        VelocitySpectrum(component="z")
    s = VelocitySpectrum()
    with pytest.raises(ValueError, match="no frames"):
        s.shell_spectrum
    s.accumulate(f)
    with pytest.raises(ValueError, match="L = 9"):
        s.accumulate(_gas(rng, 9.0))
    with pytest.raises(ValueError, match="wavelength_lo"):
        s.band(4.0, 2.0)
    with pytest.raises(ValueError, match="wavelength_lo"):
        s.band(0.5, 2.0)
    with pytest.raises(ValueError, match="no mode"):
        s.band(5.0, 5.1)
    still = Snapshot(f.positions, np.zeros_like(f.velocities), f.species, 8.0)
    with pytest.raises(ValueError, match="identically zero"):
        velocity_spectrum([still]).shell_spectrum
    with pytest.raises(ValueError, match="at least one"):
        velocity_spectrum([])


def test_plot_draws_the_spectrum_and_the_null_line():
    import matplotlib

    matplotlib.use("Agg")
    rng = np.random.default_rng(6)
    s = velocity_spectrum([_gas(rng, 10.0)], wavelength_min=2.0)
    ax = s.plot()
    x, y = ax.lines[0].get_data()
    np.testing.assert_allclose(y, s.shell_spectrum)
    assert ax.lines[1].get_ydata()[0] == 1.0


def test_state_dict_round_trip_goes_on_accumulating_bit_for_bit():
    """from_state_dict(state_dict()) after some frames, then more frames: the same sums as one
    accumulator over all of them; an empty one round-trips empty."""
    from warplane.analysis import VelocitySpectrum

    rng = np.random.default_rng(4)
    L = 12.0
    frames = [Snapshot(rng.uniform(0, L, (50, 2)), rng.normal(size=(50, 2)), np.repeat([1, -1], 25), L, float(i))
              for i in range(4)]
    whole = VelocitySpectrum(wavelength_min=2.0)
    for f in frames:
        whole.accumulate(f)
    part = VelocitySpectrum(wavelength_min=2.0)
    for f in frames[:2]:
        part.accumulate(f)
    back = VelocitySpectrum.from_state_dict(part.state_dict())
    for f in frames[2:]:
        back.accumulate(f)
    assert back.n_frames == 4 and np.array_equal(back.mode_spectrum, whole.mode_spectrum)
    assert np.array_equal(back.shell_spectrum, whole.shell_spectrum)
    empty = VelocitySpectrum.from_state_dict(VelocitySpectrum(3.0, "x").state_dict())
    assert empty.n_frames == 0 and empty.component == "x" and empty.wavelength_min == 3.0
