"""Transverse coherence kappa (warplane.analysis.gas): analytic cases.

* independent velocities: E[kappa] = 0, standard error sqrt(2/P) (P ordered same-cell pairs);
* a smooth field v = A sin(k x) at uniformly random positions: E[kappa] -> sinc^2(k w / 2), w the cell
  width (the cell mean of sin over a cell is the centre value times sinc(k w / 2));
* that field plus independent noise of variance s^2: kappa = sinc^2 (A^2/2) / (A^2/2 + s^2);
* the same physics in two box sizes gives the same kappa.
"""

import math

import numpy as np
import pytest

from warplane import Snapshot
from warplane.analysis import (GAS_DEMIXING_MAX, SpeciesDemixing, TransverseCoherence, coherence_phase,
                               demixing_phase, species_demixing,
                               transverse_coherence)


def _frame(rng, L, rho=1.0, v_of_x=None, noise=1.0):
    N = 2 * int(round(rho * L * L / 2))
    pos = rng.uniform(0.0, L, (N, 2))
    vy = noise * rng.normal(size=N)
    if v_of_x is not None:
        vy = vy + v_of_x(pos[:, 0])
    vel = np.column_stack([rng.normal(size=N), vy])
    return Snapshot(pos, vel, np.repeat([1, -1], N // 2), L)


def _sinc2(k, w):
    a = 0.5 * k * w
    return (math.sin(a) / a) ** 2


def test_independent_velocities_give_zero_within_the_analytic_error():
    rng = np.random.default_rng(0)
    c = transverse_coherence([_frame(rng, 40.0) for _ in range(10)], cell_size=2.0)
    P = c.pairs_per_frame * c.n_frames
    # the null error from the data's fourth moments equals sqrt(2/P) for equal variances
    assert c.null_error == pytest.approx(math.sqrt(2.0 / P), rel=0.05)
    assert abs(c.coherence) < 4.0 * c.null_error
    # the un-normalized ratio sits at its gas value <1/n_c> (Poisson counts of mean 4 here)
    assert c.variance_ratio == pytest.approx(c.gas_variance_ratio, abs=4 * 0.03 * c.gas_variance_ratio + 0.01)
    assert 0.2 < c.gas_variance_ratio < 0.4


def test_null_error_matches_the_spread_over_realizations():
    rng = np.random.default_rng(1)
    vals, errs = [], []
    for _ in range(300):
        c = transverse_coherence([_frame(rng, 12.0)], cell_size=2.0)
        vals.append(c.coherence)
        errs.append(c.null_error)
    assert abs(np.mean(vals)) < 4 * np.std(vals) / math.sqrt(len(vals))
    assert np.std(vals) == pytest.approx(np.mean(errs), rel=0.15)


@pytest.mark.parametrize("lam", [40.0, 20.0])
def test_smooth_collective_flow_gives_sinc_squared(lam):
    rng = np.random.default_rng(2)
    k = 2 * np.pi / lam
    c = TransverseCoherence(cell_size=2.0)
    for _ in range(8):   # sampling error of the two means ~0.002 each (N = 12800 a frame)
        c.accumulate(_frame(rng, 40.0, rho=8.0, v_of_x=lambda x: 3.0 * np.sin(k * x), noise=0.0))
    assert c.coherence == pytest.approx(_sinc2(k, 2.0), abs=0.008)
    assert c.coherence > 0.96
    assert c.variance_ratio == pytest.approx(_sinc2(k, 2.0), abs=0.01)


def test_flow_plus_noise_gives_the_flow_share_of_the_variance():
    rng = np.random.default_rng(3)
    lam, A, s = 40.0, 2.0, 1.0
    k = 2 * np.pi / lam
    c = transverse_coherence([_frame(rng, 40.0, v_of_x=lambda x: A * np.sin(k * x), noise=s) for _ in range(10)])
    expected = _sinc2(k, 2.0) * (A * A / 2) / (A * A / 2 + s * s)
    assert c.coherence == pytest.approx(expected, abs=4 * c.null_error + 0.01)


@pytest.mark.parametrize("flow", [False, True])
def test_same_physics_same_value_in_two_box_sizes(flow):
    rng = np.random.default_rng(4)
    k = 2 * np.pi / 10.0
    f = (lambda x: 1.5 * np.sin(k * x)) if flow else None
    small = transverse_coherence([_frame(rng, 20.0, v_of_x=f) for _ in range(36)])
    large = transverse_coherence([_frame(rng, 60.0, v_of_x=f) for _ in range(4)])
    tol = 4.0 * math.hypot(small.null_error, large.null_error)
    assert small.coherence == pytest.approx(large.coherence, abs=tol)
    if not flow:
        assert abs(large.coherence) < 4 * large.null_error


def test_subtract_mean_removes_a_uniform_drift():
    rng = np.random.default_rng(5)
    fr = [_frame(rng, 20.0, v_of_x=lambda x: 0.0 * x + 5.0) for _ in range(3)]
    assert transverse_coherence(fr).coherence > 0.9           # a uniform drift is perfectly collective
    assert abs(transverse_coherence(fr, subtract_mean=True).coherence) < 0.1


def test_state_dict_round_trip_continues_exactly():
    rng = np.random.default_rng(6)
    frames = [_frame(rng, 16.0, v_of_x=np.sin) for _ in range(4)]
    whole = transverse_coherence(frames)
    part = transverse_coherence(frames[:2])
    rest = TransverseCoherence.from_state_dict(part.state_dict())
    for s in frames[2:]:
        rest.accumulate(s)
    assert rest.coherence == whole.coherence and rest.null_error == whole.null_error
    assert TransverseCoherence.from_state_dict(TransverseCoherence().state_dict()).n_frames == 0


def test_as_fields():
    rng = np.random.default_rng(7)
    c = transverse_coherence([_frame(rng, 16.0)])
    f = c.as_fields()
    assert f["transverse_coherence"] == c.coherence and f["transverse_coherence_error"] == c.null_error
    assert f["transverse_coherence_cell"] == 2.0 and f["transverse_coherence_frames"] == 1
    still = Snapshot(np.random.default_rng(0).uniform(0, 8, (64, 2)), np.zeros((64, 2)), np.repeat([1, -1], 32), 8.0)
    g = transverse_coherence([still]).as_fields()
    assert g["transverse_coherence"] is None and g["transverse_coherence_frames"] == 1
    assert TransverseCoherence().as_fields()["transverse_coherence_cell"] is None


def test_validation_messages():
    with pytest.raises(ValueError, match="cell_size must be > 0, got 0.0"):
        TransverseCoherence(cell_size=0.0)
    with pytest.raises(ValueError, match="cell_size must be .*> 0, got True"):
        TransverseCoherence(cell_size=True)
    with pytest.raises(ValueError, match="component must be 'x' or 'y'"):
        TransverseCoherence(component="z")
    c = TransverseCoherence()
    with pytest.raises(ValueError, match="no frames accumulated"):
        c.coherence
    with pytest.raises(ValueError, match="must be a warplane.Snapshot"):
        c.accumulate(object())
    rng = np.random.default_rng(8)
    with pytest.raises(ValueError, match=r"cell_size must be in \(0, L = 4\]"):
        TransverseCoherence(cell_size=5.0).accumulate(_frame(rng, 4.0))
    c.accumulate(_frame(rng, 8.0))
    with pytest.raises(ValueError, match="earlier frames had L = 8"):
        c.accumulate(_frame(rng, 10.0))
    still = Snapshot(rng.uniform(0, 8, (64, 2)), np.zeros((64, 2)), np.repeat([1, -1], 32), 8.0)
    with pytest.raises(ValueError, match="identically zero"):
        transverse_coherence([still]).coherence
    sparse = Snapshot([[0.5, 0.5], [5.5, 5.5]], [[0, 1.0], [0, -1.0]], [1, -1], 8.0)
    with pytest.raises(ValueError, match="no cell holds two particles"):
        transverse_coherence([sparse]).coherence
    with pytest.raises(ValueError, match="at least one snapshot"):
        transverse_coherence([])


def test_coherence_phase_splits_only_disordered_flow():
    assert coherence_phase("turbulence", 0.3, 0.05, 0.1, threshold=0.3) == "gas"
    assert coherence_phase("turbulence", 0.3, 0.05, 0.5, threshold=0.3) == "turbulence"
    assert coherence_phase("gas", 0.3, 0.05, 0.5, threshold=0.3) == "turbulence"
    assert coherence_phase("turbulence", 0.3, 0.2, 0.1, threshold=0.3) == "turbulence"   # Phi spikes (Fig. 5)
    assert coherence_phase("turbulence", 0.7, 0.05, 0.1, threshold=0.3) == "turbulence"
    for other in ("lane", "jammed", "no-flow"):
        assert coherence_phase(other, 0.3, 0.05, 0.1, threshold=0.3) == other
    assert coherence_phase("turbulence", 0.3, 0.05, None, threshold=0.3) == "turbulence"
    assert coherence_phase("turbulence", 0.3, 0.05, float("nan"), threshold=0.3) == "turbulence"


def test_demixing_phase_splits_only_disordered_flow_by_psi():
    """The psi split: the chosen threshold by default, disordered flow only, psi missing: unchanged."""
    assert GAS_DEMIXING_MAX == 0.1
    assert demixing_phase("turbulence", 0.10, 0.02, 0.065) == "gas"            # (20, 0) at L = 80
    assert demixing_phase("turbulence", 0.15, 0.05, 0.197) == "turbulence"     # (10, 0) at L = 80
    assert demixing_phase("gas", 0.3, 0.05, 0.5) == "turbulence"
    assert demixing_phase("turbulence", 0.3, 0.05, 0.15, threshold=0.2) == "gas"
    assert demixing_phase("turbulence", 0.3, 0.2, 0.01) == "turbulence"       # Phi spikes (Fig. 5)
    for other in ("lane", "jammed", "no-flow"):
        assert demixing_phase(other, 0.1, 0.05, 0.01) == other
    assert demixing_phase("turbulence", 0.1, 0.05, None) == "turbulence"
    assert demixing_phase("turbulence", 0.1, 0.05, float("nan")) == "turbulence"


def test_demixing_phase_of_a_random_mixture_and_of_stripes():
    """From positions and species: species shuffled over a lattice (psi ~ 0) split as gas-like, stripes
    of 4 rows (f = 1 - 3/(4 w) = 0.81 of the first-shell pairs alike: psi ~ 0.69) as turbulence-like."""
    L, n = 20.0, 20
    g = (np.arange(n) + 0.5) * (L / n)
    x, y = np.meshgrid(g, g, indexing="ij")
    pos = np.stack([x.ravel(), y.ravel()], axis=1)
    v = np.zeros_like(pos)
    rng = np.random.default_rng(3)
    mixed = rng.permutation(np.repeat([-1, 1], n * n // 2)).astype(np.int8)
    stripes = (1 - 2 * ((np.arange(n * n) % n) // 4 % 2)).astype(np.int8)
    psi_mixed = species_demixing([Snapshot(pos, v, mixed, L, 0.0)]).demixing
    psi_stripes = species_demixing([Snapshot(pos, v, stripes, L, 0.0)]).demixing
    assert abs(psi_mixed) < GAS_DEMIXING_MAX < psi_stripes
    assert demixing_phase("turbulence", 0.1, 0.02, psi_mixed) == "gas"
    assert demixing_phase("turbulence", 0.1, 0.02, psi_stripes) == "turbulence"


# ---- SpeciesDemixing: the local demixing psi (the second candidate) ------------------------------

def _lattice(L, species_of_row):
    """Square lattice of spacing 1 filling an L x L box, species set by the row (y)."""
    g = np.arange(L) + 0.5
    X, Y = np.meshgrid(g, g, indexing="xy")
    pos = np.column_stack([X.ravel(), Y.ravel()])
    sp = np.array([species_of_row(int(y)) for y in Y.ravel() - 0.5], dtype=np.int8)
    return Snapshot(pos, np.zeros_like(pos), sp, float(L))


@pytest.mark.parametrize("w", [1, 2, 5])
def test_demixing_of_stripes_matches_the_lattice_count(w):
    """Alternating stripes w rows wide (L = 20: 20/w stripes, periodic): f = 1 - 3 / (4 w) exactly
    (4 first-shell pairs a site at r = 1 and sqrt 2 < 1.5; 3 of them cross each stripe edge)."""
    L = 20
    d = species_demixing([_lattice(L, lambda y: 1 if (y // w) % 2 == 0 else -1)])
    N = L * L
    f0 = 2 * (N / 2) * (N / 2 - 1) / (N * (N - 1))
    assert d.pairs == 4 * N
    assert d.same_fraction == pytest.approx(1 - 3 / (4 * w), abs=1e-12)
    assert d.random_fraction == pytest.approx(f0, abs=1e-12)
    assert d.demixing == pytest.approx((1 - 3 / (4 * w) - f0) / (1 - f0), abs=1e-12)


def test_demixing_of_random_labels_is_zero_on_average():
    """Species shuffled at random over fixed random positions: psi averages to 0 (within 4
    standard errors of the mean over 200 shuffles), each shuffle within a few hundredths."""
    rng = np.random.default_rng(3)
    base = _frame(rng, 30.0)
    vals = []
    for _ in range(200):
        sp = rng.permutation(base.species)
        vals.append(species_demixing([Snapshot(base.positions, base.velocities, sp, base.L)]).demixing)
    vals = np.array(vals)
    assert abs(vals.mean()) < 4 * vals.std(ddof=1) / math.sqrt(len(vals))
    assert np.abs(vals).max() < 0.06


@pytest.mark.parametrize("L", [4.0, 4.6, 7.0, 9.5])
def test_demixing_counts_pairs_like_a_plain_double_loop(L):
    """An independent reference: every unordered pair by a Python double loop, minimum image (L = 4:
    2 cells across, the brute-force branch; 4.6, 7 and 9.5: the cell branch, 3, 4 and 6 cells)."""
    rng = np.random.default_rng(5)
    s = _frame(rng, L)
    x, sp, L = s.positions, s.species, s.L
    same = pairs = 0
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            d = x[i] - x[j]
            d -= L * np.round(d / L)
            if d @ d < 1.5 ** 2:
                pairs += 1
                same += int(sp[i] == sp[j])
    d = species_demixing([s, s])
    assert d.pairs == 2 * pairs and d.same_fraction == pytest.approx(same / pairs, abs=1e-15)
    assert d.n_frames == 2 and d.frame_values[0] == d.frame_values[1] == pytest.approx(d.demixing)
    assert d.block_error() is None


def test_demixing_validation_messages():
    s = _frame(np.random.default_rng(0), 6.0)
    with pytest.raises(ValueError, match="r_shell"):
        SpeciesDemixing(0.0)
    with pytest.raises(ValueError, match=r"r_shell must be in \(0, L/2 = 3\)"):
        SpeciesDemixing(3.5).accumulate(s)
    with pytest.raises(ValueError, match="no frame"):
        SpeciesDemixing().demixing
    with pytest.raises(ValueError, match="at least one snapshot"):
        species_demixing([])
    d = SpeciesDemixing().accumulate(s)
    with pytest.raises(ValueError, match="earlier frames had L = 6"):
        d.accumulate(_frame(np.random.default_rng(1), 8.0))
