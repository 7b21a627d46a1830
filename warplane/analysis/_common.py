"""Shared input checks and binning for :mod:`warplane.analysis` (pure numpy)."""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["check_snapshot", "positive", "n_bins", "bin_index"]


def check_snapshot(snapshot, name: str = "snapshot"):
    """Return (positions, velocities, species, L) of a Snapshot-like object, validated.

    Any object with ``positions`` (N, 2), ``velocities`` (N, 2), ``species`` (N,) in {+1, -1} and a
    positive box side ``L`` is accepted (a :class:`warplane.Snapshot` is one).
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


def positive(name: str, value, allow_none: bool = False):
    """A finite real number > 0 (or None when allowed), as float."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def n_bins(L: float, width: float, name: str) -> int:
    """Number of bins round(L / width) that tile [0, L) exactly (bin width L / n).

    ``width`` must lie in (0, L]; the actual bin width is L / n, close to ``width``.
    """
    width = positive(name, width)
    if width > L * (1 + 1e-12):
        raise ValueError(f"{name} must be in (0, L = {L:g}], got {width!r}")
    return max(1, int(round(L / width)))


def bin_index(coord: np.ndarray, L: float, n: int) -> np.ndarray:
    """Bin of each coordinate for n bins of width L / n tiling [0, L) (coordinates wrapped into the box).

    Same rule as the device reduction: floor(x / (L / n)), clipped to n - 1.
    """
    w = L / n
    c = np.asarray(coord, dtype=np.float64)
    if c.size and (c.min() < 0.0 or c.max() >= L):
        c = np.mod(c, L)
    return np.minimum((c / w).astype(np.intp), n - 1)
