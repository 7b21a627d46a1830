"""Pair potentials: the numpy table (warplane.potentials) against itself and the device kernels; the
Yukawa option (Dzubiella, Hoffmann & Loewen, PRE 65, 021402) end to end: forces and energies
against an O(N^2) reference, the initial protocol, the energy balance, validation, TOML, checkpoints."""

import math

import numpy as np
import pytest
import warp as wp

import warplane as wl
from warplane import kernels
from warplane.analysis import energy_balance, pair_potential_energy
from warplane.potentials import POTENTIAL_TABLE, POTENTIALS, get_potential

from device_checks import reciprocal_mismatches
from reference import PAIR_FORMS, reference_pairs

YUKAWA = dict(potential="yukawa", kappa=4.0, cutoff=3.0)


def params_for(name, **kw):
    extra = {"kappa": 2.5} if "kappa" in POTENTIAL_TABLE[name].parameters else {}
    return wl.Params(potential=name, **{**extra, **kw})


# ---------------------------------------------------------------------------------- reference


def reference_forces(pos, L, p):
    """All-pairs minimum-image forces, per-particle energies (half of each pair) and total energy:
    tests/reference.py's independent numpy forms, at the cut-off of ``p``."""
    f, e_i = reference_pairs(pos, L, p.potential, p.epsilon, p.sigma, p.kappa, p.cutoff)
    return f, e_i, e_i.sum()


def test_the_reference_shift_is_the_tables():
    """The reference shifts phi to zero at the cut-off with its own form: the table's shift agrees."""
    for name in POTENTIALS:
        p = params_for(name, sigma=1.2, epsilon=0.7, L=40.0, density=0.5)
        _, phi_c = PAIR_FORMS[name](np.float64(p.cutoff ** 2), p)
        assert -phi_c == pytest.approx(p.energy_shift, rel=1e-13, abs=1e-15)


def snapshot_of(pos, L):
    n = len(pos)
    return wl.Snapshot(pos, np.zeros((n, 2)), np.tile([1, -1], n // 2), L)


# ---------------------------------------------------------------------------------- the table


def test_kernel_and_host_tables_name_the_same_potentials():
    assert set(kernels._pair_funcs(wp.float64)) == set(POTENTIALS) == {"wca", "lj", "yukawa"}
    assert wl.Params(**YUKAWA).potential == "yukawa"
    with pytest.raises(ValueError, match="unknown potential"):
        kernels.get_kernels(wp.float64, "morse")


def test_pair_params_fields_come_from_the_potential_table():
    """A potential's own parameter is a PairParams field because its table entry names it, filled from
    the Params field of that name (0 for the potentials that do not read it)."""
    own = {name for pot in POTENTIAL_TABLE.values() for name in pot.parameters}
    assert set(kernels.PAIR_PARAMETERS) == own == {"kappa"}
    for dtype in (wp.float32, wp.float64):
        k = kernels.get_kernels(dtype, "yukawa")
        assert set(k.PairParams.vars) == {"rc2", "shift", "epsilon", "sigma", "sigma2"} | own
        p = wl.Params(**YUKAWA)
        pp = kernels.pair_params(k, p)
        assert pp.kappa == pytest.approx(p.kappa) and pp.sigma2 == pytest.approx(p.sigma ** 2)
        assert kernels.pair_params(k, wl.Params(L=10.0)).kappa == 0.0


@pytest.mark.parametrize("name", POTENTIALS)
def test_table_force_is_minus_the_derivative_of_the_energy(name):
    p = params_for(name, sigma=1.2, epsilon=0.7, L=40.0, density=0.5)
    pot = POTENTIAL_TABLE[name]
    r = np.linspace(0.85 * p.sigma, p.cutoff, 60)[:-1]
    h = 1e-6 * p.sigma
    numeric = -(pot.energy(r + h, p) - pot.energy(r - h, p)) / (2 * h)
    np.testing.assert_allclose(pot.force(r, p), numeric, rtol=1e-6, atol=1e-8 * p.epsilon / p.sigma)
    np.testing.assert_allclose(pot.pair_force(r, p), pot.force(r, p), rtol=0)


@pytest.mark.parametrize("name", POTENTIALS)
def test_shifted_energy_vanishes_at_the_cutoff(name):
    p = params_for(name)
    pot = POTENTIAL_TABLE[name]
    assert p.cutoff == pot.default_cutoff * p.sigma
    assert p.energy_shift == pot.shift(p)
    assert abs(pot.energy(p.cutoff, p) + p.energy_shift) < 1e-15
    assert pot.pair_energy(p.cutoff * (1 - 1e-9), p) == pytest.approx(0.0, abs=1e-8)
    assert pot.pair_energy(p.cutoff, p) == 0.0 and pot.pair_force(p.cutoff * 1.01, p) == 0.0


def test_yukawa_table_is_the_screened_coulomb_form():
    p = wl.Params(**YUKAWA, sigma=1.1, epsilon=2.0, L=20.0)
    pot = get_potential("yukawa")
    for r in (0.7, 1.1, 2.0, 3.0):
        phi = 2.0 * (1.1 / r) * math.exp(-4.0 * (r - 1.1))
        assert pot.energy(r, p) == pytest.approx(phi, rel=1e-14)
        assert pot.force(r, p) == pytest.approx(phi * (1.0 / r + 4.0), rel=1e-14)
    assert p.energy_shift == pytest.approx(-2.0 * (1.1 / 3.0) * math.exp(-4.0 * (3.0 - 1.1)), rel=1e-14)


# ---------------------------------------------------------------------------------- device vs reference


def _gas(rng, n, L, rmin, fixed):
    fixed = np.asarray(fixed, float)
    pts = list(fixed)
    while len(pts) < n:
        q = rng.uniform(0, L, 2)
        d = np.array(pts) - q
        d -= L * np.round(d / L)
        if np.min(np.sum(d * d, -1)) > rmin ** 2:
            pts.append(q)
    return np.array(pts)


@pytest.mark.parametrize("builder", ["hashgrid", "cells"])
@pytest.mark.parametrize("crowded", [False, True])
def test_yukawa_forces_and_energies_match_all_pairs_reference(builder, crowded):
    rng = np.random.default_rng(5)
    L = 13.0
    rc = YUKAWA["cutoff"]
    fixed = [[0.05, 5.0], [L - 0.9, 5.0],          # a pair across x = 0
             [6.0, 0.1], [6.0, L - 0.6],          # across y = 0
             [3.0, 9.5], [3.0 + rc - 1e-7, 9.5],  # just inside the cut-off
             [9.0, 2.5], [9.0, 2.5 + rc + 1e-7]]  # just outside
    # crowded: overlaps down to 0.45 sigma at rho = 1.33 (every particle has ~38 neighbours)
    n, rmin = (224, 0.45) if crowded else (100, 0.8)
    pos = _gas(rng, n, L, rmin, fixed)
    p = wl.Params(L=L, density=n / L ** 2, **YUKAWA)
    sim = wl.Simulation.from_snapshot(p, snapshot_of(pos, L), neighbor_builder=builder)
    f_ref, e_ref, total = reference_forces(pos, L, p)
    scale = np.abs(f_ref).max()
    np.testing.assert_allclose(sim.forces(), f_ref, rtol=1e-11, atol=1e-12 * scale)
    sim.engine.state.finish()
    np.testing.assert_allclose(sim.engine.state.e.numpy(), e_ref, rtol=1e-11, atol=1e-12 * np.abs(e_ref).max())
    assert sim.potential_energy() == pytest.approx(total, rel=1e-12)
    assert pair_potential_energy(snapshot_of(pos, L), p) == pytest.approx(total, rel=1e-12)
    assert np.abs(sim.forces().sum(axis=0)).max() < 1e-10 * scale * n  # third law
    # float32 kernels follow to single-precision rounding (reference at the float32 positions)
    pos32 = pos.astype(np.float32).astype(np.float64)
    sim32 = wl.Simulation.from_snapshot(p, snapshot_of(pos32, L), neighbor_builder=builder, precision="float32")
    np.testing.assert_allclose(sim32.forces(), reference_forces(pos32, L, p)[0], rtol=2e-5, atol=2e-6 * scale)


def test_yukawa_serial_step_matches_full_row_step():
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=0, **YUKAWA)
    snap = wl.Simulation(p, seed=3).snapshot()
    half = wl.Simulation.from_snapshot(p, snap)
    full = wl.Simulation.from_snapshot(p, snap)
    full.engine.state.serial_step = False
    half.run(200)
    full.run(200)
    np.testing.assert_allclose(half.snapshot().positions, full.snapshot().positions, rtol=0, atol=1e-8)


# ---------------------------------------------------------------------------------- runs


@pytest.fixture(scope="module")
def yukawa_start():
    """The paper's protocol at rho = 1 with the Yukawa pair potential (kappa = 4, cut at 3 sigma)."""
    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=500, **YUKAWA)
    sim = wl.Simulation(p, seed=2)
    return p, sim


def test_yukawa_initial_protocol_starts_and_stays_finite(yukawa_start):
    p, sim = yukawa_start
    th = sim.thermo()
    assert all(np.isfinite(v) for v in th.values())
    snap = sim.snapshot()
    assert np.all(np.isfinite(snap.positions)) and np.all(np.isfinite(snap.velocities))
    assert th["potential_energy"] == pytest.approx(pair_potential_energy(snap, p), rel=1e-12)
    assert sim.neighbor_list_builds >= 1 and sim.engine.state.nlist.r_list == pytest.approx(3.0 + 0.4)


def test_yukawa_run_keeps_the_energy_balance(yukawa_start):
    """eq. ene along a driven Yukawa run: the residual is within the Verlet scheme's O(dt^2) energy
    error, falls ~4x when dt halves, and a dropped term breaks the balance."""
    p0, sim0 = yukawa_start
    res = {}
    for dt in (0.001, 0.0005):
        p = p0.replace(dt=dt)
        sim = wl.Simulation.from_snapshot(p, sim0.snapshot())
        rows, force2 = [], []

        def record(s):
            rows.append(s.thermo())
            force2.append(float(np.sum(s.forces() ** 2)))

        record(sim)
        sim.attach(record, every=1)
        sim.run(int(round(0.3 / dt)))
        series = {k: np.array([r[k] for r in rows]) for k in rows[0]}
        assert np.all(np.isfinite(series["total_energy"]))
        eb = energy_balance(series, p)
        tol = p.dt ** 2 / (8 * p.mass) * max(force2) + eb.quadrature_error_bound()
        assert abs(eb.residual) < tol, (dt, eb.residual, tol)
        t = eb.time
        trap = lambda f: float(np.sum(0.5 * np.diff(t) * (f[1:] + f[:-1])))  # noqa: E731
        for dropped in (eb.excess_rate_x, eb.excess_rate_y, eb.housekeeping_rate):
            assert abs(eb.residual - trap(dropped)) > tol
        res[dt] = eb.residual
    assert 2.5 < res[0.001] / res[0.0005] < 6.5, res


def test_yukawa_checkpoint_restores_the_potential(yukawa_start, tmp_path):
    from warplane.io import load_checkpoint, save_checkpoint

    p, sim0 = yukawa_start
    sim = wl.Simulation.from_snapshot(p, sim0.snapshot())
    sim.run(50)
    save_checkpoint(sim, tmp_path / "c.npz")
    back = load_checkpoint(tmp_path / "c.npz")
    assert back.params == p and back.params.kappa == 4.0 and back.params.cutoff == 3.0
    sim.run(100)
    back.run(100)
    assert np.array_equal(sim.snapshot().positions, back.snapshot().positions)


def test_ensemble_replicas_must_share_the_potential_parameters():
    a = wl.Params(L=12.0, init_steps=0, **YUKAWA)
    with pytest.raises(ValueError, match="'kappa'"):
        wl.Ensemble([a, a.replace(kappa=3.0)])
    with pytest.raises(ValueError, match="'cutoff'"):
        wl.Ensemble([a, a.replace(cutoff=2.5)])


# ---------------------------------------------------------------------------------- parameters


@pytest.mark.parametrize("kw,match", [
    (dict(potential="yukawa"), r"'kappa' is required.*> 0"),
    (dict(potential="yukawa", kappa=0.0), r"'kappa' must be > 0"),
    (dict(potential="yukawa", kappa=-2.0), r"'kappa' must be > 0"),
    (dict(potential="yukawa", kappa=float("inf")), r"'kappa' must be finite"),
    (dict(potential="yukawa", kappa="4"), r"'kappa' must be a number"),
    (dict(kappa=4.0), r"'kappa' applies only to potential 'yukawa'"),
    (dict(potential="lj", cutoff=0.0), r"'cutoff' must be > 0"),
    (dict(potential="lj", cutoff=float("nan")), r"'cutoff' must be finite"),
    (dict(potential="yukawa", kappa=4.0, cutoff=-1.0), r"'cutoff' must be > 0"),
    (dict(cutoff=2.5), r"'cutoff' of potential 'wca' is fixed at 2\^\(1/6\) sigma"),
    (dict(L=10.0, potential="yukawa", kappa=4.0, cutoff=3.0), r"'L' must be >= 12"),
])
def test_invalid_kappa_and_cutoff_name_the_key_and_range(kw, match):
    with pytest.raises(ValueError, match=match):
        wl.Params(**kw)


def test_cutoff_defaults_and_replace():
    assert wl.Params().cutoff == 2 ** (1 / 6) and wl.Params(potential="lj").cutoff == 2.5
    y = wl.Params(potential="yukawa", kappa=4.0)
    assert y.cutoff == 3.0 and wl.Params(potential="yukawa", kappa=4.0, sigma=2.0, density=0.2).cutoff == 6.0
    assert wl.Params(cutoff=2 ** (1 / 6)).cutoff == wl.Params().cutoff  # WCA's own cut is accepted
    assert wl.Params(potential="lj", cutoff=3.5).replace(V0=1.0).cutoff == 3.5  # an explicit cut-off stays
    assert wl.Params().replace(potential="lj").cutoff == 2.5  # a default one follows the potential
    assert wl.Params(potential="lj").replace(sigma=1.2, density=0.5).cutoff == pytest.approx(3.0)


def test_older_parameter_dicts_load_and_defaults_are_not_written():
    old = {"L": 80.0, "density": 1.0, "V0": 4.0, "ax": 1.0, "friction_ratio": 1.0, "mass": 1.0, "sigma": 1.0,
           "epsilon": 1.0, "dt": 0.001, "potential": "wca", "v_init": 6.0, "init_steps": 1000}
    assert wl.Params.from_dict(old) == wl.Params() and wl.Params().to_dict() == old
    assert wl.Params.from_dict({**old, "potential": "lj"}).to_dict() == {**old, "potential": "lj"}
    lj = wl.Params(potential="lj", cutoff=3.0)
    assert lj.to_dict()["cutoff"] == 3.0 and wl.Params.from_dict(lj.to_dict()) == lj
    y = wl.Params(**YUKAWA)
    assert wl.Params.from_dict(y.to_dict()) == y and (y.to_dict()["kappa"], y.to_dict()["cutoff"]) == (4.0, 3.0)


def test_toml_round_trip(tmp_path):
    from warplane.config import load_config

    f = tmp_path / "yukawa.toml"
    f.write_text('[params]\nL = 12.0\npotential = "yukawa"\nkappa = 4.0\ncutoff = 3.0\n'
                 '[run]\nsteps = 10\nmovie = false\n')
    assert wl.Params.from_toml(f, table="params") == wl.Params(L=12.0, **YUKAWA)
    cfg = load_config(f)
    assert cfg.params == wl.Params(L=12.0, **YUKAWA)
    g = tmp_path / "again.toml"
    g.write_text(cfg.to_toml())
    assert load_config(g).params == cfg.params
    h = tmp_path / "lj.toml"
    h.write_text('[params]\nL = 12.0\npotential = "lj"\ncutoff = 2.0\n[run]\nsteps = 10\n')
    lj = load_config(h).params
    g.write_text(load_config(h).to_toml())
    assert lj.cutoff == 2.0 and load_config(g).params == lj


# ---------------------------------------------------------------------------------- reciprocal


def test_float32_pair_reciprocal_is_the_division_bitwise_on_the_cpu():
    """kernels.rcp_f32 (the pair potentials' 1/r^2 and 1/r) gives the bits of 1.0f / x and of numpy's
    IEEE division over its whole range (device_checks.reciprocal_mismatches; the CUDA case, where it is
    CUDA's division without the slow-path test, is in test_cuda.py)."""
    assert reciprocal_mismatches("cpu") == ""


MORSE_ROW = '''
def _morse_energy(r, p):
    x = np.exp(-p.alpha * (r - p.sigma))
    return p.epsilon * (x * x - 2.0 * x)


def _morse_force(r, p):
    x = np.exp(-p.alpha * (r - p.sigma))
    return 2.0 * p.alpha * p.epsilon * (x * x - x)


POTENTIAL_TABLE["morse"] = PairPotential("morse", 2.5, _morse_energy, _morse_force, parameters=("alpha",),
                                         description="Morse eps [e^(-2 alpha (r - s)) - 2 e^(-alpha (r - s))]")
'''

MORSE_FUNC = '''
    def morse_pair(r2: dtype, pp: PairParams):
        r = wp.sqrt(r2)
        x = wp.exp(-pp.alpha * (r - pp.sigma))
        e = pp.epsilon * (x * x - dtype(2.0) * x)
        ff = dtype(2.0) * pp.alpha * pp.epsilon * (x * x - x) * rcp(r)
        return ff, e

    morse_pair.__name__ = morse_pair.__qualname__ = "morse_pair" + tag
    funcs["morse"] = wp.func(morse_pair)
'''

MORSE_CHECK = '''
import numpy as np
import warplane as wl
from warplane.potentials import POTENTIAL_TABLE

rng = np.random.default_rng(3)
L = 12.0
side = 10
a = L / side
pos = (np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) + 0.5) * a
pos += rng.uniform(-0.1, 0.1, pos.shape)
p = wl.Params(L=L, density=len(pos) / L ** 2, potential="morse", potential_params={"alpha": 2.0}, cutoff=2.5,
              init_steps=0)
assert p.alpha == 2.0 and p.to_dict()["potential_params"] == {"alpha": 2.0}
assert wl.Params.from_dict(p.to_dict()) == p
sim = wl.Simulation.from_snapshot(p, wl.Snapshot(pos, np.zeros_like(pos), np.tile([1, -1], len(pos) // 2), L))
d = pos[:, None, :] - pos[None, :, :]
d -= L * np.round(d / L)
r = np.hypot(d[..., 0], d[..., 1])
np.fill_diagonal(r, np.inf)
pot = POTENTIAL_TABLE["morse"]
fmag = np.where(np.isfinite(r), pot.pair_force(np.where(np.isfinite(r), r, 1.0), p), 0.0)
f_ref = np.sum((fmag / np.where(np.isfinite(r), r, 1.0))[..., None] * d, axis=1)
e_ref = 0.5 * np.sum(np.where(np.isfinite(r), pot.pair_energy(np.where(np.isfinite(r), r, 1.0), p), 0.0))
np.testing.assert_allclose(sim.forces(), f_ref, rtol=1e-10, atol=1e-10 * np.abs(f_ref).max())
assert abs(sim.potential_energy() - e_ref) < 1e-9 * abs(e_ref)
sim.run(20)
print("morse ok", sim.potential_energy())
'''


@pytest.mark.slow
def test_a_new_potential_with_its_own_parameter_touches_the_table_and_its_wp_func_only(tmp_path):
    """A copy of the package with Morse (its own parameter ``alpha``) added in two places only -- a row
    of potentials.POTENTIAL_TABLE and a wp.func in kernels/forces.py's _pair_funcs -- runs it: Params
    validates and stores ``alpha`` (``potential_params``), the CPU forces and energy match the O(N^2)
    numpy sum of the table's own functions."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "warplane"
    pkg = tmp_path / "warplane"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    pot = pkg / "potentials.py"
    text = pot.read_text()
    anchor = "#: Accepted values of ``Params.potential``."
    assert anchor in text
    pot.write_text(text.replace(anchor, MORSE_ROW + anchor))
    forces = pkg / "kernels" / "forces.py"
    text = forces.read_text()
    anchor = '    assert set(funcs) == set(POTENTIALS)'
    assert anchor in text
    forces.write_text(text.replace(anchor, MORSE_FUNC + anchor))
    out = subprocess.run([sys.executable, "-c", MORSE_CHECK], cwd=tmp_path, capture_output=True, text=True,
                         env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)}, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "morse ok" in out.stdout
