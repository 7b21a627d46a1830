"""warplane.validation: every check names the parameter and the allowed range, and returns the value
converted; the modules that validate their arguments give the same messages through it."""

import ast
from pathlib import Path

import numpy as np
import pytest

import warplane as wl
from warplane import validation as v

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("kw,text", [
    (dict(low=0), ">= 0"), (dict(low=0, low_open=True), "> 0"), (dict(high=5), "<= 5"),
    (dict(high=5.0, high_open=True), "< 5"), (dict(low=0.0, high=0.01, low_open=True), "in (0, 0.01]"),
    (dict(low=1, high=3), "in [1, 3]"), (dict(low=4 * 2 ** (1 / 6)), ">= 4.49"), ({}, ""),
])
def test_describe_range(kw, text):
    assert v.describe_range(**kw) == text


def test_require_real_accepts_and_converts():
    assert v.require_real("x", 3, low=0) == 3.0 and isinstance(v.require_real("x", 3, low=0), float)
    assert v.require_real("x", np.float32(0.5), low=0.0, high=1.0) == 0.5
    assert v.require_real("x", None, allow_none=True) is None
    assert v.require_real("x", 0.0, low=0.0) == 0.0            # a closed bound is allowed


@pytest.mark.parametrize("value,kw,message", [
    ("fast", dict(low=0.0), "parameter 'p' must be a number >= 0, got 'fast' of type str"),
    (True, dict(low=0.0), "parameter 'p' must be a number >= 0, got True of type bool"),
    (float("inf"), dict(low=0.0, low_open=True, note="in sigma"), "parameter 'p' must be finite and > 0 (in sigma), got inf"),
    (0.0, dict(low=0.0, low_open=True), "parameter 'p' must be > 0, got 0.0"),
    (0.02, dict(low=0.0, low_open=True, high=0.01), "parameter 'p' must be in (0, 0.01], got 0.02"),
    (1.0, dict(high=1.0, high_open=True), "parameter 'p' must be < 1, got 1.0"),
    (None, dict(low=0.0), "parameter 'p' must be a number >= 0, got None of type NoneType"),
])
def test_require_real_messages(value, kw, message):
    with pytest.raises(ValueError) as err:
        v.require_real("parameter 'p'", value, **kw)
    assert str(err.value) == message


def test_require_int():
    assert v.require_int("n", 5, low=1) == 5
    assert v.require_int("n", np.int64(8), low=0, multiple=4) == 8
    assert v.require_int("n", 1000.0, low=0, integral_float=True) == 1000
    for value, kw, message in [
        (1.5, dict(low=0), "run key 'n' must be an integer >= 0, got 1.5"),
        (True, dict(low=0), "run key 'n' must be an integer >= 0, got True"),
        (1000.0, dict(low=0), "run key 'n' must be an integer >= 0, got 1000.0"),
        (0, dict(low=1), "run key 'n' must be an integer >= 1, got 0"),
        (7, dict(low=1, high=5), "run key 'n' must be an integer in [1, 5], got 7"),
        (6, dict(low=2, multiple=4), "run key 'n' must be an integer >= 2 and a multiple of 4, got 6"),
    ]:
        with pytest.raises(ValueError) as err:
            v.require_int("run key 'n'", value, **kw)
        assert str(err.value) == message


def test_require_int_text_without_a_subject_for_argparse():
    assert v.require_int_text(None, "12", low=0) == 12
    with pytest.raises(ValueError) as err:
        v.require_int_text(None, "x", low=0)
    assert str(err.value) == "must be an integer >= 0, got 'x'"
    with pytest.raises(ValueError, match=r"^--fps must be an integer in \[1, 120\], got 0$"):
        v.require_int_text("--fps", "0", low=1, high=120)


def test_require_choice_str_bool():
    assert v.require_choice("p", "LJ", ("wca", "lj"), casefold=True) == "lj"
    assert v.require_choice("p", "x", ("x", "y")) == "x"
    for value in ("LJ", 3, ["x"], None):
        with pytest.raises(ValueError) as err:
            v.require_choice("parameter 'p'", value, ("wca", "lj"), note="pair potentials")
        assert str(err.value) == f"parameter 'p' must be one of ('wca', 'lj') (pair potentials), got {value!r}"
    assert v.require_str("k", "a") == "a" and v.require_bool("k", False) is False
    with pytest.raises(ValueError, match="^run key 'k' must be a string, got 5 of type int$"):
        v.require_str("run key 'k'", 5)
    with pytest.raises(ValueError, match="^run key 'k' must be true or false, got 1$"):
        v.require_bool("run key 'k'", 1)


def test_require_number_list_gives_the_sweep_messages():
    assert v.require_number_list("sweep key 'V0'", [1, 2.5], 0.0) == (1.0, 2.5)
    assert v.require_number_list("sweep key 'seeds'", (0, 3), 0, integer=True) == (0, 3)
    for value, kw, message in [
        (0.5, dict(example="V0 = [1.0, 2.0]"), "sweep key 'V0' must be a list, e.g. V0 = [1.0, 2.0], got 0.5"),
        ([], {}, "sweep key 'V0' must be a non-empty list"),
        ([1.0, -2.0], {}, "sweep key 'V0' must hold finite numbers >= 0.0, got -2.0 in [1.0, -2.0]"),
        ([1.0, float("nan")], {}, "sweep key 'V0' must hold finite numbers >= 0.0, got nan in [1.0, nan]"),
        ([1, 1.0], {}, "sweep key 'V0' has repeated values: [1.0, 1.0]"),
    ]:
        with pytest.raises(ValueError) as err:
            v.require_number_list("sweep key 'V0'", value, 0.0, **kw)
        assert str(err.value) == message
    with pytest.raises(ValueError, match="must hold integers >= 0, got 1.5"):
        v.require_number_list("sweep key 'seeds'", [1.5], 0, integer=True)


def test_require_snapshot_and_snapshot_of():
    p = wl.Params(L=10.0, init_steps=0)
    snap = wl.Snapshot(np.zeros((100, 2)), np.zeros((100, 2)), np.repeat([1, -1], 50).astype(np.int8), 10.0)
    x, vel, s, L = v.require_snapshot(snap)
    assert x.shape == (100, 2) and vel.dtype == np.float64 and L == 10.0
    v.require_snapshot_of(p, snap)
    v.require_snapshot_of(None, object())       # nothing to compare with
    with pytest.raises(ValueError, match="frame must be a warplane.Snapshot"):
        v.require_snapshot(object(), "frame")
    with pytest.raises(ValueError, match=r"snapshot box side L = 10 does not match params.L = 12"):
        v.require_snapshot_of(p.replace(L=12.0), snap)


def test_the_modules_give_the_same_messages_through_it():
    """Params, the run configuration, the CLI's integer options, render and analysis checks."""
    from warplane import config
    from warplane.analysis import order_parameter
    from warplane.cli import _count
    from warplane.render._checks import positive_int

    with pytest.raises(ValueError, match=r"^parameter 'dt' must be in \(0, 0\.01\] \(stability of the WCA core\), got 0\.02$"):
        wl.Params(dt=0.02)
    with pytest.raises(ValueError, match=r"^parameter 'potential' must be one of \('wca', 'lj', 'yukawa'\), got 'morse'$"):
        wl.Params(potential="morse")
    assert wl.Params(potential="LJ").potential == "lj"
    with pytest.raises(ValueError, match=r"^run key 'skin' must be > 0 \(Verlet-list skin in sigma\), got -1$"):
        config.RunConfig(steps=10, skin=-1)
    with pytest.raises(ValueError, match=r"^run key 'thermo_every' must be an integer >= 1, got 0$"):
        config.RunConfig(steps=10, thermo_every=0)
    with pytest.raises(Exception, match=r"^must be an integer >= 1, got 0$"):
        _count("0")
    with pytest.raises(ValueError, match=r"^fps must be an integer in \[1, 120\], got 121$"):
        positive_int("fps", 121, 1, 120)
    snap = wl.Snapshot(np.zeros((4, 2)), np.zeros((4, 2)), np.array([1, -1, 1, -1], np.int8), 4.0)
    with pytest.raises(ValueError, match=r"^axis must be one of \('x', 'y'\)"):
        order_parameter(snap, axis="z")


def test_validation_imports_no_warp():
    """params.py, analysis/ and validation.py stay free of Warp (they import no warplane module that does)."""
    tree = ast.parse((ROOT / "warplane" / "validation.py").read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert imported <= {"__future__", "math", "numbers", "typing", "numpy"}, imported
    assert not any(isinstance(n, ast.ImportFrom) and n.level for n in ast.walk(tree))   # no relative imports


def test_check_skin():
    from warplane.validation import check_skin

    assert check_skin(0.4) == 0.4 and check_skin(0) == 0.0 and check_skin(2.0, cutoff=1.0) == 2.0
    for value, message in ((float("nan"), "must be finite and >= 0"), (-1.0, "must be >= 0"),
                           (True, "must be a number"), (3.0, "must be in [0, 2]")):
        with pytest.raises(ValueError) as info:
            check_skin(value, cutoff=1.0 if value == 3.0 else None)
        assert str(info.value).startswith(f"skin {message}"), info.value
