"""Argument validation: small functions that check one value and raise a ``ValueError`` naming
the parameter and what is allowed.

Every ``require_*`` function takes the parameter's name as the caller's messages spell it (e.g.
``"parameter 'dt'"``, ``"run key 'steps'"``, ``"strip_width"``; None for a message without a
subject, as argparse adds its own), checks one value and returns it converted (``float``, ``int``,
the canonical choice ...).  The messages share one form::

    <name> must be <what is allowed>, got <value>

Used by :mod:`warplane.params`, :mod:`warplane.config`, :mod:`warplane.cli`,
:mod:`warplane.render` and :mod:`warplane.analysis`.  This module does not touch Warp (and holds
no physics).
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Sequence

import numpy as np

__all__ = ["check_skin", "describe_range", "require_real", "require_int", "require_int_text", "require_choice", "require_str",
           "require_bool", "require_number_list", "require_snapshot", "require_snapshot_of"]


def _subject(name: str | None) -> str:
    return f"{name} " if name else ""


def _bound(x) -> str:
    return str(int(x)) if isinstance(x, numbers.Integral) else f"{x:.4g}"


def describe_range(low=None, high=None, low_open: bool = False, high_open: bool = False) -> str:
    """The text of an interval as the messages write it.

    Parameters
    ----------
    low, high : float or int, optional
        The bounds; None: unbounded on that side.  Written with 4 significant digits.
    low_open, high_open : bool, optional
        True: the bound itself is excluded.  Default False (included).

    Returns
    -------
    str
        ``">= 0"``, ``"> 0"``, ``"<= 5"``, ``"in (0, 0.01]"`` ...; ``""`` without bounds.
    """
    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{_bound(low)}, {_bound(high)}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {_bound(low)}"
    if high is not None:
        return f"{'<' if high_open else '<='} {_bound(high)}"
    return ""


def require_real(name: str | None, value: Any, low=None, high=None, *, low_open: bool = False,
                 high_open: bool = False, note: str | None = None, allow_none: bool = False) -> float | None:
    """A finite real number (not a bool) in the given interval, as float.

    Parameters
    ----------
    name : str or None
        The parameter as the message names it, e.g. ``"parameter 'dt'"``.
    value : Any
        The value to check.
    low, high : float, optional
        Bounds of the allowed interval (None: unbounded).
    low_open, high_open : bool, optional
        True: the bound is excluded (``> low``, ``< high``).  Default False.
    note : str, optional
        Added in parentheses after the interval, e.g. ``"Verlet-list skin in sigma"``.
    allow_none : bool, optional
        True: None is accepted and returned as None.  Default False.

    Returns
    -------
    float or None
        ``float(value)``.
    """
    if value is None and allow_none:
        return None
    allowed = describe_range(low, high, low_open, high_open)
    if note:
        allowed = f"{allowed} ({note})" if allowed else f"({note})"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{_subject(name)}must be a number{' ' + allowed if allowed else ''}, got {value!r} "
                         f"of type {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{_subject(name)}must be finite{' and ' + allowed if allowed else ''}, got {value!r}")
    if ((low is not None and (x <= low if low_open else x < low))
            or (high is not None and (x >= high if high_open else x > high))):
        raise ValueError(f"{_subject(name)}must be {allowed}, got {value!r}")
    return x


def check_skin(skin: Any, cutoff: float | None = None) -> float:
    """The Verlet-list skin ``skin`` as float, if it is a finite real number >= 0 (and, with
    ``cutoff``, <= 2 ``cutoff``, the range of :class:`warplane.neighbors.NeighborList`); else a
    ValueError naming ``skin`` and that range.

    Parameters
    ----------
    skin : Any
        The value to check, in sigma.
    cutoff : float or None, default None
        The interaction cut-off in sigma; None: no upper bound is checked here.

    Returns
    -------
    float
    """
    return require_real("skin", skin, 0.0, None if cutoff is None else 2.0 * cutoff,
                        note="Verlet-list skin in sigma, at most twice the cut-off")


def require_int(name: str | None, value: Any, low=None, high=None, *, multiple: int = 1,
                integral_float: bool = False) -> int:
    """An integer (not a bool) in [low, high], a multiple of ``multiple``, as int.

    Parameters
    ----------
    name : str or None
        The parameter as the message names it, e.g. ``"run key 'steps'"``.
    value : Any
        The value to check.
    low, high : int, optional
        Bounds of the allowed range, both included (None: unbounded).
    multiple : int, optional
        The value must be a multiple of it; default 1.
    integral_float : bool, optional
        True: a float with an integral value (``1000.0``, as TOML files may hold) is accepted.
        Default False.

    Returns
    -------
    int
        ``int(value)``.
    """
    if integral_float and isinstance(value, float) and value.is_integer():
        value = int(value)
    ok = not isinstance(value, bool) and isinstance(value, numbers.Integral)
    ok = ok and (low is None or value >= low) and (high is None or value <= high) and value % multiple == 0
    if not ok:
        rng = describe_range(low, high)
        mult = f" and a multiple of {multiple}" if multiple > 1 else ""
        raise ValueError(f"{_subject(name)}must be an integer{' ' + rng if rng else ''}{mult}, got {value!r}")
    return int(value)


def require_int_text(name: str | None, text: str, low=None, high=None) -> int:
    """An integer written as text (a command-line argument) in [low, high].

    Parameters
    ----------
    name : str or None
        The parameter as the message names it; None for argparse, which names the option itself.
    text : str
        The text to read, e.g. ``"1000"``.
    low, high : int, optional
        Bounds of the allowed range, both included (None: unbounded).

    Returns
    -------
    int
        The integer.
    """
    try:
        value = int(text)
    except (TypeError, ValueError):
        rng = describe_range(low, high)
        raise ValueError(f"{_subject(name)}must be an integer{' ' + rng if rng else ''}, got {text!r}") from None
    return require_int(name, value, low, high)


def require_choice(name: str | None, value: Any, choices: Sequence, *, casefold: bool = False,
                   note: str | None = None):
    """One of ``choices``.

    Parameters
    ----------
    name : str or None
        The parameter as the message names it, e.g. ``"run key 'precision'"``.
    value : Any
        The value to check.
    choices : sequence
        The allowed values (written in the message as a tuple).
    casefold : bool, optional
        True: a string is compared in lower case and returned lower-cased (choices are lower
        case).  Default False.
    note : str, optional
        Added in parentheses after the choices, e.g. what each one means.

    Returns
    -------
    Any
        The value (lower-cased with ``casefold``).
    """
    key = value.lower() if casefold and isinstance(value, str) else value
    try:
        ok = key in tuple(choices)
    except TypeError:  # an unhashable or incomparable value
        ok = False
    if not ok:
        extra = f" ({note})" if note else ""
        raise ValueError(f"{_subject(name)}must be one of {tuple(choices)!r}{extra}, got {value!r}")
    return key


def require_str(name: str | None, value: Any) -> str:
    """A string.

    Parameters
    ----------
    name : str or None
        The parameter as the message names it.
    value : Any
        The value to check.

    Returns
    -------
    str
        ``value``.
    """
    if not isinstance(value, str):
        raise ValueError(f"{_subject(name)}must be a string, got {value!r} of type {type(value).__name__}")
    return value


def require_bool(name: str | None, value: Any) -> bool:
    """True or False (not 0 / 1).

    Parameters
    ----------
    name : str or None
        The parameter as the message names it, e.g. ``"run key 'movie'"``.
    value : Any
        The value to check.

    Returns
    -------
    bool
        ``value``.
    """
    if not isinstance(value, bool):
        raise ValueError(f"{_subject(name)}must be true or false, got {value!r}")
    return value


def require_number_list(name: str | None, value: Any, low, *, integer: bool = False,
                        example: str | None = None) -> tuple:
    """A non-empty list of distinct finite numbers (or integers) >= ``low``, as a tuple.

    Parameters
    ----------
    name : str or None
        The parameter as the message names it, e.g. ``"sweep key 'V0'"``.
    value : Any
        The value to check: a list or tuple.
    low : float or int
        Smallest allowed element (included); written in the message as given (``0.0``, ``0``).
    integer : bool, optional
        True: the elements must be integers (returned as int); default False (returned as float).
    example : str, optional
        An example shown when ``value`` is no list, e.g. ``"V0 = [1.0, 2.0]"``.

    Returns
    -------
    tuple
        The elements, converted.
    """
    if not isinstance(value, (list, tuple)):
        eg = f", e.g. {example}" if example else ""
        raise ValueError(f"{_subject(name)}must be a list{eg}, got {value!r}")
    if len(value) == 0:
        raise ValueError(f"{_subject(name)}must be a non-empty list")
    out = []
    for v in value:
        ok = not isinstance(v, bool) and isinstance(v, numbers.Integral if integer else numbers.Real)
        ok = ok and (integer or math.isfinite(v)) and v >= low
        if not ok:
            kind = "integers" if integer else "finite numbers"
            raise ValueError(f"{_subject(name)}must hold {kind} >= {low}, got {v!r} in {list(value)!r}")
        out.append(int(v) if integer else float(v))
    if len(set(out)) != len(out):
        raise ValueError(f"{_subject(name)}has repeated values: {out!r}")
    return tuple(out)


def require_snapshot(snapshot: Any, name: str = "snapshot"):
    """(positions, velocities, species, L) of a Snapshot-like object, validated.

    Any object with ``positions`` (N, 2), ``velocities`` (N, 2), ``species`` (N,) and a finite box
    side ``L`` > 0 is accepted (a :class:`warplane.Snapshot` is one).

    Parameters
    ----------
    snapshot : Any
        The object to read.
    name : str, optional
        What the message calls it; default "snapshot".

    Returns
    -------
    tuple
        ``(x, v, s, L)``: float64 arrays (N, 2), (N, 2), the species array (N,) and ``float(L)``.
    """
    try:
        x = np.asarray(snapshot.positions, dtype=np.float64)
        v = np.asarray(snapshot.velocities, dtype=np.float64)
        s = np.asarray(snapshot.species)
        L = float(snapshot.L)
    except AttributeError:
        raise ValueError(f"{name} must be a warplane.Snapshot (positions, velocities, species, L), "
                         f"got {type(snapshot).__name__}") from None
    n = x.shape[0] if x.ndim == 2 else -1
    if x.shape != (n, 2) or v.shape != (n, 2) or s.shape != (n,):
        raise ValueError(f"{name}: positions and velocities must be (N, 2) and species (N,), got "
                         f"{x.shape}, {v.shape}, {s.shape}")
    if not (math.isfinite(L) and L > 0):
        raise ValueError(f"{name}: box side L must be finite and > 0, got {L!r}")
    return x, v, s, L


def require_snapshot_of(params: Any, snapshot: Any) -> None:
    """Refuse a snapshot that does not belong to ``params`` (box side or particle number).

    Parameters
    ----------
    params : warplane.Params or None
        The parameters the snapshot should belong to; None: nothing is checked.
    snapshot : warplane.Snapshot
        The state (its ``L`` and ``species`` are read).
    """
    if params is None:
        return
    if not math.isclose(float(snapshot.L), params.L, rel_tol=1e-9):
        raise ValueError(f"snapshot box side L = {snapshot.L:g} does not match params.L = {params.L:g}")
    n = len(snapshot.species)
    if n != params.N:
        raise ValueError(f"snapshot has N = {n} particles but params.N = {params.N}")
