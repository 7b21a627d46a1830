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
    """Mean particle velocity per cell (the paper's Fig. 2 and 3(a), right panels).

    Built by :func:`velocity_field`; arrays are indexed row = y cell, column = x cell
    (``u[j, i]`` is at (x[i], y[j])), the layout ``matplotlib.quiver(x, y, u, v)`` and
    ``imshow(..., origin="lower")`` expect.

    Parameters
    ----------
    x : numpy.ndarray
        Shape (nx,). Cell centres along x, in sigma.
    y : numpy.ndarray
        Shape (ny,). Cell centres along y, in sigma.
    u, v : numpy.ndarray
        Shape (ny, nx). Mean x and y velocity of the particles in each cell, in sqrt(epsilon / m) (0 where empty).
    count : numpy.ndarray
        Shape (ny, nx). Number of particles per cell (int).
    cell_size : float
        Actual cell width L / n, in sigma.
    L : float
        Box side, in sigma.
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
        """Arrows along the mean velocity, coloured by its magnitude (paper Fig. 2, right panels).

        Arrows have unit length (direction only); empty cells get zero-length arrows.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or None, default None
            Axes to draw into; None: a new 4 x 4 inch figure.
        cmap : str, default "viridis"
            Matplotlib colour map of the speed.
        colorbar : bool, default True
            Add a colour bar of ``|<v>|``.
        **quiver_kw : Any
            Passed to ``ax.quiver`` (override ``pivot``, ``scale``, ``width``).

        Returns
        -------
        matplotlib.axes.Axes
        """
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
    """Per-cell particle counts and sums of ``values`` on an n x n grid of cells tiling the box.

    Parameters
    ----------
    positions : numpy.ndarray
        Shape (N, 2). Particle positions, in sigma (wrapped into [0, L) if outside).
    values : array_like
        Shape (N,) or (N, k). Per-particle quantities to sum per cell.
    L : float
        Box side, in sigma.
    n : int
        Cells per side (cell width L / n); >= 1.

    Returns
    -------
    count : numpy.ndarray
        Shape (n, n). Particles per cell (int), rows = y cells.
    sums : numpy.ndarray
        Shape (k, n, n) or (n, n) for 1-D ``values``. Sums of ``values`` per cell, rows = y cells.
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

    The grid has n = round(L / cell_size) cells per side of width L / n.  Empty cells get
    u = v = 0 and count = 0.

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) and box side ``L``.
    cell_size : float, default 2.0
        Requested cell width, in sigma; in (0, L].

    Returns
    -------
    VelocityField
    """
    x, vel, _, L = check_snapshot(snapshot)
    n = n_bins(L, cell_size, "cell_size")
    count, sums = cell_sums(x, vel, L, n)
    inv = np.divide(1.0, count, out=np.zeros(count.shape), where=count > 0)
    w = L / n
    centres = (np.arange(n) + 0.5) * w
    return VelocityField(centres, centres.copy(), sums[0] * inv, sums[1] * inv, count, w, L)
