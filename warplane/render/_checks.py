"""Argument checks shared by :mod:`warplane.render` (every bad value raises ValueError naming it)."""

from __future__ import annotations

import math
import numbers

__all__ = ["positive_number", "positive_int", "check_params_snapshot"]


def positive_number(name: str, value, allow_none: bool = False, allow_zero: bool = False):
    """A finite real number > 0 (>= 0 with ``allow_zero``), or None when allowed, as float."""
    if value is None and allow_none:
        return None
    ok = (not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(value)
          and (value >= 0 if allow_zero else value > 0))
    if not ok:
        raise ValueError(f"{name} must be a finite number {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return float(value)


def positive_int(name: str, value, low: int = 1, high: int | None = None, multiple: int = 1) -> int:
    """An integer in [low, high] that is a multiple of ``multiple``."""
    ok = not isinstance(value, bool) and isinstance(value, numbers.Integral)
    ok = ok and low <= value and (high is None or value <= high) and value % multiple == 0
    if not ok:
        rng = f"[{low}, {high}]" if high is not None else f">= {low}"
        mult = f" and a multiple of {multiple}" if multiple > 1 else ""
        raise ValueError(f"{name} must be an integer {rng}{mult}, got {value!r}")
    return int(value)


def check_params_snapshot(params, snapshot) -> None:
    """Raise ValueError when a snapshot does not belong to ``params`` (box side or particle number)."""
    if params is None:
        return
    if not math.isclose(float(snapshot.L), params.L, rel_tol=1e-9):
        raise ValueError(f"snapshot box side L = {snapshot.L:g} does not match params.L = {params.L:g}")
    n = len(snapshot.species)
    if n != params.N:
        raise ValueError(f"snapshot has N = {n} particles but params.N = {params.N}")
