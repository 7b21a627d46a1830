"""The docstrings that the API reference shows are complete.

Every public name in ``__all__`` of :mod:`warplane`, :mod:`warplane.analysis`, :mod:`warplane.render`,
:mod:`warplane.io` and :mod:`warplane.live` that is a function or a class has a docstring, and every parameter of its
signature (``self`` / ``cls`` aside; ``*args`` / ``**kwargs`` by their names) has an entry in a
numpy-style ``Parameters`` (or ``Other Parameters``) section: a line ``name :`` (or ``a, b :`` for a
group) at the section's indentation.  A class's constructor parameters are described in the class
docstring (the one the reference shows).  For classes, every public method, classmethod and
staticmethod is checked the same way, and every public property must have a docstring.  Dunder
methods are not checked on their own (``__init__``'s parameters belong to the class docstring).

Module constants in ``__all__`` are not callables; they must have an ``autodata`` entry with a
description in docs/api.md instead (those of :mod:`warplane.sweep` and
:mod:`warplane.sweep.dask_runner` too).
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import pytest

import warplane
from warplane import analysis, io, live, render, sweep
from warplane.sweep import dask_runner

ROOT = Path(__file__).resolve().parents[1]
MODULES = (warplane, analysis, render, io, live)
# modules whose constants need an autodata entry too (their callables' Parameters sections are not
# complete yet, so they are not in MODULES)
CONSTANT_MODULES = MODULES + (sweep, dask_runner)

_SECTION_NAMES = ("Parameters", "Other Parameters")


def _sections(doc: str) -> dict[str, list[str]]:
    """Split a numpy-style docstring into {section title: its lines} (a title underlined by dashes)."""
    lines = inspect.cleandoc(doc).splitlines()
    out: dict[str, list[str]] = {}
    current = None
    i = 0
    while i < len(lines):
        title = lines[i].strip()
        if i + 1 < len(lines) and title and re.fullmatch(r"-{3,}", lines[i + 1].strip()):
            current = title
            out.setdefault(current, [])
            i += 2
            continue
        if current is not None:
            out[current].append(lines[i])
        i += 1
    return out


def documented_parameters(doc: str | None) -> set[str]:
    """Names that have an entry ``name :`` (or ``a, b :``) in the Parameters sections of ``doc``."""
    names: set[str] = set()
    if not doc:
        return names
    for title, body in _sections(doc).items():
        if title not in _SECTION_NAMES:
            continue
        indents = [len(ln) - len(ln.lstrip()) for ln in body if ln.strip()]
        if not indents:
            continue
        base = min(indents)
        for ln in body:
            if not ln.strip() or len(ln) - len(ln.lstrip()) != base:
                continue
            m = re.match(r"\s*([\\*\w]+(?:\s*,\s*[\\*\w]+)*)\s*:(?:\s|$)", ln)
            if m:
                names.update(n.strip().replace("\\", "").lstrip("*") for n in m.group(1).split(","))
    return names


def _signature_params(func, drop_first: bool) -> list[str] | None:
    """The parameter names of ``func``'s signature (``self`` / ``cls`` aside); None where Python
    cannot read the signature (then its parameters cannot be checked: an offence, not a pass)."""
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return None
    params = list(sig.parameters.values())
    if drop_first and params and params[0].name in ("self", "cls"):
        params = params[1:]
    return [p.name for p in params if p.name not in ("self", "cls")]


def _constructor(cls):
    """The Python-level ``__init__`` (or ``__new__``) of a warplane class, None if only builtins define it."""
    for klass in cls.__mro__:
        if not klass.__module__.startswith("warplane"):
            continue
        for name in ("__init__", "__new__"):
            if name in vars(klass):
                return getattr(cls, name)
    return None


def _defined_in(obj) -> str | None:
    try:
        return Path(inspect.getsourcefile(inspect.unwrap(obj))).resolve().relative_to(ROOT).as_posix()
    except (TypeError, ValueError):
        return None


def collect():
    """[(qualified name, docstring, parameter names, source file)] of everything the test checks."""
    items = []
    for mod in MODULES:
        for name in mod.__all__:
            obj = getattr(mod, name)
            qual = f"{mod.__name__}.{name}"
            if inspect.isclass(obj):
                init = _constructor(obj)
                params = _signature_params(init, drop_first=True) if init is not None else []
                items.append((qual, obj.__doc__, params, _defined_in(obj)))
                seen: set[str] = set()
                for klass in obj.__mro__:
                    if not klass.__module__.startswith("warplane"):
                        continue
                    for mname, member in vars(klass).items():
                        if mname.startswith("_") or mname in seen:
                            continue
                        seen.add(mname)
                        mqual = f"{qual}.{mname}"
                        if isinstance(member, property):
                            items.append((mqual, member.__doc__, [], _defined_in(member.fget)))
                        elif isinstance(member, staticmethod):
                            items.append((mqual, member.__func__.__doc__,
                                          _signature_params(member.__func__, drop_first=False),
                                          _defined_in(member.__func__)))
                        elif isinstance(member, classmethod):
                            items.append((mqual, member.__func__.__doc__,
                                          _signature_params(member.__func__, drop_first=True),
                                          _defined_in(member.__func__)))
                        elif inspect.isfunction(member):
                            items.append((mqual, member.__doc__, _signature_params(member, drop_first=True),
                                          _defined_in(member)))
            elif callable(obj):
                items.append((qual, obj.__doc__, _signature_params(obj, drop_first=False), _defined_in(obj)))
    return items


def offenders(items=None):
    """{qualified name: what is missing} for every incomplete docstring (of ``items``, as
    :func:`collect` returns them; None: all of them)."""
    out = {}
    for qual, doc, params, _ in collect() if items is None else items:
        if not (doc and doc.strip()):
            out[qual] = "no docstring"
            continue
        if params is None:
            out[qual] = "its signature cannot be read (inspect.signature fails), so its parameters cannot be checked"
            continue
        missing = [p for p in params if p not in documented_parameters(doc)]
        if missing:
            out[qual] = f"parameters not described: {', '.join(missing)}"
    return out


def test_the_parser_reads_numpy_parameter_sections():
    doc = """Summary.

    Parameters
    ----------
    a, b : float
        Two numbers.
    c :
        Untyped.
    *args : int
        Extra.
    \\**kwargs
        Not an entry (no colon).
    d : int, optional
        The text mentions e : here, which is no entry.

    Returns
    -------
    f : float
    """
    assert documented_parameters(doc) == {"a", "b", "c", "args", "d"}


def test_an_unreadable_signature_is_an_offence():
    assert _signature_params(type, drop_first=False) is None      # a builtin without a signature
    assert _signature_params(lambda self, x, *a, **k: None, drop_first=True) == ["x", "a", "k"]
    items = [("documented", "Summary.\n\nParameters\n----------\nx : int\n    A number.\n", ["x"], None),
             ("unreadable", "Summary.", None, None)]
    assert list(offenders(items)) == ["unreadable"] and "cannot be read" in offenders(items)["unreadable"]


def test_every_public_function_and_class_documents_its_parameters():
    bad = offenders()
    if bad:
        pytest.fail(f"{len(bad)} incomplete docstring(s) in the API reference:\n"
                    + "\n".join(f"  {k}: {v}" for k, v in sorted(bad.items())), pytrace=False)


def test_public_constants_have_a_described_autodata_entry():
    api = (ROOT / "docs" / "api.md").read_text()
    missing = []
    for mod in CONSTANT_MODULES:
        for name in mod.__all__:
            if callable(getattr(mod, name)):
                continue
            m = re.search(rf"^\.\. autodata:: {re.escape(mod.__name__)}\.{name}\n\n   \S", api, re.M)
            if not m:
                missing.append(f"{mod.__name__}.{name}")
    assert not missing, f"public constants without a described autodata entry in docs/api.md: {missing}"
