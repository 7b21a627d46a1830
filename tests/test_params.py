"""Parameter validation: every invalid value raises ValueError naming the parameter."""

import warnings

import pytest

import warplane as wl


def test_defaults_follow_the_paper():
    p = wl.Params()
    assert (p.L, p.density, p.N, p.dt, p.v_init, p.init_steps, p.potential) == (80.0, 1.0, 6400, 0.001, 6.0, 1000, "wca")
    assert p.ax == 1.0
    assert wl.Params(ax=2.0, friction_ratio=0.25).ay == 0.5   # a_y = (a_y/a_x) a_x
    assert wl.Params(ax=3.0, friction_ratio=0.0).ay == 0.0
    assert p.cutoff == pytest.approx(2 ** (1 / 6))
    assert p.energy_shift == pytest.approx(1.0)  # WCA: +epsilon
    lj = wl.Params(potential="lj")
    assert lj.cutoff == 2.5 and lj.energy_shift == pytest.approx(-4 * (2.5 ** -12 - 2.5 ** -6))


@pytest.mark.parametrize("name,value,match", [
    ("L", 0.0, "'L'"), ("L", -5.0, "'L'"), ("L", float("nan"), "'L'"), ("L", "80", "'L'"), ("L", 3.0, "'L'"),
    ("density", 0.0, "'density'"), ("density", -1.0, "'density'"), ("density", 3.0, "'density'"),
    ("V0", -1.0, "'V0'"), ("V0", float("inf"), "'V0'"), ("V0", True, "'V0'"),
    ("ax", -0.1, "'ax'"), ("friction_ratio", -0.5, "'friction_ratio'"),
    ("mass", 0.0, "'mass'"), ("sigma", -1.0, "'sigma'"), ("epsilon", 0.0, "'epsilon'"),
    ("dt", 0.0, "'dt'"), ("dt", 0.05, "'dt'"), ("dt", -0.001, "'dt'"),
    ("potential", "morse", "'potential'"), ("potential", 3, "'potential'"),
    ("v_init", -6.0, "'v_init'"), ("init_steps", -1, "'init_steps'"), ("init_steps", 2.5, "'init_steps'"),
])
def test_invalid_values_name_the_parameter(name, value, match):
    with pytest.raises(ValueError, match=match):
        wl.Params(**{name: value})


def test_init_steps_has_the_upper_bound_of_a_runs_steps():
    from warplane.limits import MAX_STEPS

    assert wl.Params(init_steps=MAX_STEPS).init_steps == MAX_STEPS
    for value in (MAX_STEPS + 1, 2 ** 63 - 1):
        with pytest.raises(ValueError, match=r"parameter 'init_steps' must be an integer in \[0, 1000000000000\]"):
            wl.Params(init_steps=value)


@pytest.mark.parametrize("kw", [dict(potential="lj", cutoff=1e-300), dict(potential="lj", cutoff=1e-25),
                                dict(potential="yukawa", kappa=4.0, cutoff=1e-300)])
def test_a_cutoff_at_which_the_potential_overflows_names_cutoff_and_its_range(kw):
    with pytest.raises(ValueError, match=r"parameter 'cutoff' = 1e-\d+ is too small .* allowed: .* >= [\d.e+-]+ sigma"):
        wl.Params(L=10.0, **kw)
    assert wl.Params(L=10.0, potential="lj", cutoff=1e-20).cutoff == 1e-20    # finite there (the skin limits runs)


def test_simulation_with_such_parameters_raises_value_errors_naming_them():
    with pytest.raises(ValueError, match="'cutoff'"):
        wl.Simulation(wl.Params(L=10.0, potential="lj", cutoff=1e-300, init_steps=0))
    for skin in (float("nan"), float("inf"), -0.1):
        with pytest.raises(ValueError, match=r"^skin must be .*>= 0 \(Verlet-list skin in sigma, at most twice the cut-off\)"):
            wl.Simulation(wl.Params(L=10.0, init_steps=0), skin=skin)
    with pytest.raises(ValueError, match="^skin must be finite"):
        wl.Ensemble([wl.Params(L=10.0, init_steps=0)] * 2, seeds=[0, 1], skin=float("nan"))


def test_particle_number_must_be_even_integer():
    with pytest.raises(ValueError, match="even"):
        wl.Params(L=9.0, density=1.0)  # N = 81
    with pytest.raises(ValueError, match="integer particle number"):
        wl.Params(L=10.0, density=0.555)


def test_density_the_lattice_cannot_place():
    with pytest.raises(ValueError, match="spacing") as err:
        wl.Params(L=10.0, density=1.5)
    assert "density <=" in str(err.value)


def test_large_dt_warns():
    with pytest.warns(RuntimeWarning, match="dt"):
        wl.Params(dt=0.008)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wl.Params(dt=0.001)


def test_from_dict_and_toml(tmp_path):
    p = wl.Params.from_dict({"L": 20, "V0": 5, "friction_ratio": 0.2})
    assert p.L == 20.0 and p.V0 == 5.0 and p.ay == pytest.approx(0.2)
    assert wl.Params.from_dict(p.to_dict()) == p
    with pytest.raises(ValueError, match="unknown parameter.*'Vzero'"):
        wl.Params.from_dict({"Vzero": 3})
    f = tmp_path / "p.toml"
    f.write_text('[params]\nL = 20.0\nV0 = 5.0\npotential = "lj"\n')
    q = wl.Params.from_toml(f, table="params")
    assert (q.L, q.V0, q.potential) == (20.0, 5.0, "lj")
    with pytest.raises(ValueError, match="does not exist"):
        wl.Params.from_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("L = = 3")
    with pytest.raises(ValueError, match="not valid TOML"):
        wl.Params.from_toml(bad)
    with pytest.raises(ValueError, match=r"no \[run\] table"):
        wl.Params.from_toml(f, table="run")


def test_potential_params_are_checked_against_the_potentials_table_entry():
    """``potential_params`` takes only the parameters the potential's table row names (none for the
    built-in potentials: kappa has its own field), refuses a non-mapping by name, and is left out of
    to_dict where empty, so that files written before it existed compare equal."""
    import warplane as wl

    p = wl.Params(L=20.0)
    assert p.potential_params == () and "potential_params" not in p.to_dict()
    assert wl.Params.from_dict(p.to_dict()) == p and hash(p) == hash(wl.Params.from_dict(p.to_dict()))
    with pytest.raises(ValueError, match=r"potential_params': \['alpha'\] not parameters of potential 'wca'; allowed: none"):
        wl.Params(L=20.0, potential_params={"alpha": 1.0})
    with pytest.raises(ValueError, match="potential_params' must be a mapping"):
        wl.Params(L=20.0, potential_params=5)
    with pytest.raises(AttributeError, match="no attribute 'alpha'"):
        p.alpha
