"""Shared input checks (over :mod:`warplane.validation`) and binning for :mod:`warplane.analysis` (pure numpy)."""

from __future__ import annotations

import numpy as np

from ..validation import require_real, require_snapshot

__all__ = ["check_snapshot", "positive", "n_bins", "bin_index", "pair_blocks"]


#: (positions, velocities, species, L) of a Snapshot-like object, validated
#: (:func:`warplane.validation.require_snapshot`).
check_snapshot = require_snapshot


def positive(name: str, value, allow_none: bool = False):
    """A finite real number > 0 (or None when allowed), as float."""
    return require_real(name, value, low=0.0, low_open=True, allow_none=allow_none)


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


def pair_blocks(x: np.ndarray, L: float, r_cut: float):
    """The unordered pairs i < j closer than r_cut (minimum image) by brute force, O(N^2), in row
    blocks of ~2e6 pair distances: yields (a, b, near, r2) for rows a..b-1, with r2[i - a, j] the
    squared distance and near[i - a, j] True for the pairs within r_cut."""
    n = len(x)
    block = max(1, 2_000_000 // max(n, 1))
    for a in range(0, n, block):
        b = min(n, a + block)
        d = x[a:b, None, :] - x[None, :, :]
        d -= L * np.round(d / L)
        r2 = np.einsum("ijk,ijk->ij", d, d)
        near = (np.arange(n)[None, :] > np.arange(a, b)[:, None]) & (r2 < r_cut * r_cut)
        yield a, b, near, r2
