"""The two panels of the paper's Fig. 2, as reusable matplotlib artists.

* particles: discs of diameter sigma in data units (true scale), species +1 blue, -1 white with a thin
  dark edge, each species one compound path (one fill pass); discs that cross the periodic boundary are
  drawn again at their periodic images, so the box edge cuts them as the periodic box does.
* velocity field: one :class:`~matplotlib.quiver.Quiver` of unit-length arrows along the coarse-grained
  mean velocity (orientation), coloured by its magnitude.  The field itself comes from
  :func:`warplane.analysis.velocity_field`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.patches import PathPatch
from matplotlib.path import Path
from matplotlib.colors import Normalize, to_rgba

__all__ = ["BLUE", "WHITE", "EDGE", "BACKGROUND", "ParticleArtist", "FieldArtist", "periodic_images"]

BLUE = to_rgba("#1f4fd1")        # species s = +1 (driven to +x)
WHITE = to_rgba("#ffffff")       # species s = -1 (driven to -x)
EDGE = to_rgba("#262626")        # thin dark edge of the white discs
BACKGROUND = to_rgba("#c8c8c8")  # particle-panel background (voids), so that white discs stand out


def periodic_images(positions: np.ndarray, L: float, radius: float):
    """Positions plus the periodic images of the particles within ``radius`` of a box edge.

    Returns (points (M, 2), index (M,)) where ``index`` maps each point to its particle.
    """
    x, y = positions[:, 0], positions[:, 1]
    near_x = {-L: x > L - radius, L: x < radius}
    near_y = {-L: y > L - radius, L: y < radius}
    pts, idx = [positions], [np.arange(len(positions))]
    for dx in (0.0, -L, L):
        for dy in (0.0, -L, L):
            if dx == 0.0 and dy == 0.0:
                continue
            mask = np.ones(len(positions), bool)
            if dx:
                mask &= near_x[dx]
            if dy:
                mask &= near_y[dy]
            sel = np.flatnonzero(mask)
            if sel.size:
                pts.append(positions[sel] + (dx, dy))
                idx.append(sel)
    return np.concatenate(pts), np.concatenate(idx)


class ParticleArtist:
    """Discs of diameter ``sigma`` (data units) on ``ax``; ``update(positions, species, L)`` moves them.

    All discs of one kind are one compound path (polygons of ``vertices`` corners), so that Agg fills
    each kind in one pass: blue discs; white discs as a dark disc of diameter sigma under a white one
    of diameter sigma - 2 * edge.  Three PathPatches, created once, get new paths each frame.
    """

    def __init__(self, ax, sigma: float = 1.0, edge: float | None = None, vertices: int | None = None,
                 animated: bool = False, rasterized: bool = False):
        self.ax = ax
        self.sigma = float(sigma)
        L = ax.get_xlim()[1] - ax.get_xlim()[0]
        px = ax.get_window_extent().width / L * self.sigma          # disc diameter in pixels
        if edge is None:      # edge width in data units: ~1/14 of the diameter, at least 0.6 px
            edge = max(0.6, px / 14.0) / px * self.sigma
        self.edge = min(float(edge), 0.25 * self.sigma)
        if vertices is None:
            vertices = int(np.clip(round(1.3 * px), 12, 64))
        nv = int(vertices)
        ang = np.linspace(0.0, 2.0 * np.pi, nv, endpoint=False)
        area_match = np.sqrt(2.0 * np.pi / (nv * np.sin(2.0 * np.pi / nv)))   # polygon area = disc area
        self._unit = area_match * np.column_stack([np.cos(ang), np.sin(ang)])
        kw = dict(transform=ax.transData, animated=animated, linewidth=0.0, antialiased=True,
                  rasterized=rasterized)
        empty = Path(np.zeros((1, 2)))
        self.blue = PathPatch(empty, facecolor=BLUE, **kw)
        self.white_edge = PathPatch(empty, facecolor=EDGE, **kw)
        self.white = PathPatch(empty, facecolor=WHITE, **kw)
        self.patches = (self.blue, self.white_edge, self.white)
        for p in self.patches:
            ax.add_patch(p)

    def _discs(self, centres: np.ndarray, radius: float) -> Path:
        n, nv = len(centres), len(self._unit)
        if n == 0:
            return Path(np.zeros((1, 2)))
        v = np.empty((n, nv + 1, 2))
        v[:, :nv] = centres[:, None, :] + radius * self._unit[None]
        v[:, nv] = v[:, 0]
        codes = np.full(nv + 1, Path.LINETO, dtype=Path.code_type)
        codes[0], codes[-1] = Path.MOVETO, Path.CLOSEPOLY
        return Path(v.reshape(-1, 2), np.tile(codes, n))

    def update(self, positions: np.ndarray, species: np.ndarray, L: float) -> None:
        pts, idx = periodic_images(np.asarray(positions, dtype=np.float64), L, 0.5 * self.sigma)
        plus = np.asarray(species)[idx] > 0
        r = 0.5 * self.sigma
        self.blue.set_path(self._discs(pts[plus], r))
        self.white_edge.set_path(self._discs(pts[~plus], r))
        self.white.set_path(self._discs(pts[~plus], r - self.edge))

    def draw(self) -> None:
        """Draw the three patches onto the canvas (blitting, after the background is restored)."""
        for p in self.patches:
            self.ax.draw_artist(p)


class FieldArtist:
    """Unit arrows along the cell-mean velocity, colour = ``|<v>|`` (``norm``, ``cmap``)."""

    def __init__(self, ax, field, norm: Normalize, cmap: str = "viridis", animated: bool = False):
        self.ax = ax
        self.shape = field.u.shape
        w = float(field.cell_size)
        X, Y = np.meshgrid(field.x, field.y)
        U, V, C = self.arrows(field)
        self.quiver = ax.quiver(X, Y, U, V, C, cmap=cmap, norm=norm, pivot="middle", angles="xy",
                                scale_units="xy", scale=1.0 / (0.8 * w), units="xy", width=0.12 * w,
                                headwidth=3.2, headlength=3.6, headaxislength=3.2, minlength=0.0,
                                animated=animated)

    @staticmethod
    def arrows(field):
        """(U, V, C): unit vectors along (u, v) and the speed, masked where a cell is empty."""
        sp = np.asarray(field.speed, dtype=np.float64)
        empty = (np.asarray(field.count) == 0) | (sp == 0)
        safe = np.where(empty, 1.0, sp)
        U = np.ma.masked_array(np.where(empty, 0.0, field.u / safe), mask=empty)
        V = np.ma.masked_array(np.where(empty, 0.0, field.v / safe), mask=empty)
        C = np.ma.masked_array(sp, mask=empty)
        return U, V, C

    def update(self, field) -> None:
        if field.u.shape != self.shape:
            raise ValueError(f"velocity field grid changed from {self.shape} to {field.u.shape}")
        self.quiver.set_UVC(*self.arrows(field))
