"""Coarse-grained velocity field on a grid of square cells (the paper's Figs. 2 and 3(a), right panels).

The paper shows "the corresponding velocity field" next to each snapshot without stating its
coarse-graining; here the box is tiled by n x n square cells, n = round(L / cell_size) (cell width
L / n, so the cells tile the periodic box exactly), and each cell carries the mean velocity of the
particles inside it (0 for an empty cell).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._common import bin_index, check_snapshot, n_bins

__all__ = ["VelocityField", "velocity_field", "cell_sums"]


@dataclass(frozen=True)
class VelocityField:
    """Mean particle velocity per cell.

    Attributes
    ----------
    x : (nx,) cell centres along x
    y : (ny,) cell centres along y
    u, v : (ny, nx) mean x and y velocity of the particles in each cell (0 where empty);
        row index = y cell, column index = x cell (``u[j, i]`` is at (x[i], y[j])), the layout
        ``matplotlib.quiver(x, y, u, v)`` and ``imshow(..., origin="lower")`` expect
    count : (ny, nx) number of particles per cell (int)
    cell_size : actual cell width L / n
    L : box side
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    count: np.ndarray
    cell_size: float
    L: float

    @property
    def speed(self) -> np.ndarray:
        """``|<v>|`` per cell, hypot(u, v), (ny, nx)."""
        return np.hypot(self.u, self.v)

    @property
    def density(self) -> np.ndarray:
        """Number density per cell, count / cell_size^2, (ny, nx)."""
        return self.count / self.cell_size ** 2

    @property
    def occupied(self) -> np.ndarray:
        """Boolean mask of non-empty cells, (ny, nx)."""
        return self.count > 0

    def plot(self, ax=None, cmap: str = "viridis", colorbar: bool = True, **quiver_kw):
        """Arrows along the mean velocity, coloured by its magnitude (paper Fig. 2, right panels)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(4, 4))
        sp = self.speed
        with np.errstate(invalid="ignore", divide="ignore"):
            ux = np.where(sp > 0, self.u / sp, 0.0)
            vy = np.where(sp > 0, self.v / sp, 0.0)
        kw = dict(pivot="middle", scale=1.1 * self.L / self.cell_size, width=0.004)
        kw.update(quiver_kw)
        q = ax.quiver(self.x, self.y, ux, vy, sp, cmap=cmap, **kw)
        ax.set_xlim(0, self.L)
        ax.set_ylim(0, self.L)
        ax.set_aspect("equal")
        ax.set_xlabel(r"$x/\sigma$")
        ax.set_ylabel(r"$y/\sigma$")
        if colorbar:
            ax.figure.colorbar(q, ax=ax, label=r"$|\langle \mathbf{v} \rangle|$")
        return ax


def cell_sums(positions: np.ndarray, values: np.ndarray, L: float, n: int):
    """Per-cell particle counts and sums of ``values`` ((N,) or (N, k)) on an n x n grid.

    Returns ``count`` (n, n) and ``sums`` (k, n, n) (or (n, n) for 1-D values), rows = y cells.
    """
    ix = bin_index(positions[:, 0], L, n)
    iy = bin_index(positions[:, 1], L, n)
    flat = iy * n + ix
    count = np.bincount(flat, minlength=n * n).reshape(n, n)
    vals = np.asarray(values, dtype=np.float64)
    if vals.ndim == 1:
        return count, np.bincount(flat, weights=vals, minlength=n * n).reshape(n, n)
    sums = np.stack([np.bincount(flat, weights=vals[:, k], minlength=n * n) for k in range(vals.shape[1])])
    return count, sums.reshape(vals.shape[1], n, n)


def velocity_field(snapshot, cell_size: float = 2.0) -> VelocityField:
    """Coarse-grained velocity field of one snapshot: mean velocity of the particles in each cell.

    ``cell_size`` in (0, L]; the grid has n = round(L / cell_size) cells per side of width L / n.
    Empty cells get u = v = 0 and count = 0.
    """
    x, vel, _, L = check_snapshot(snapshot)
    n = n_bins(L, cell_size, "cell_size")
    count, sums = cell_sums(x, vel, L, n)
    inv = np.divide(1.0, count, out=np.zeros(count.shape), where=count > 0)
    w = L / n
    centres = (np.arange(n) + 0.5) * w
    return VelocityField(centres, centres.copy(), sums[0] * inv, sums[1] * inv, count, w, L)
