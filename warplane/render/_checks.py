"""Argument checks shared by :mod:`warplane.render` (every bad value raises ValueError naming it);
thin names over :mod:`warplane.validation`."""

from __future__ import annotations

from ..validation import require_int, require_real, require_snapshot_of

__all__ = ["positive_number", "positive_int", "check_params_snapshot"]


def positive_number(name: str, value, allow_none: bool = False, allow_zero: bool = False):
    """A finite real number > 0 (>= 0 with ``allow_zero``), or None when allowed, as float."""
    return require_real(name, value, low=0.0, low_open=not allow_zero, allow_none=allow_none)


def positive_int(name: str, value, low: int = 1, high: int | None = None, multiple: int = 1) -> int:
    """An integer in [low, high] that is a multiple of ``multiple``."""
    return require_int(name, value, low, high, multiple=multiple)


#: Raise ValueError when a snapshot does not belong to ``params`` (box side or particle number).
check_params_snapshot = require_snapshot_of
