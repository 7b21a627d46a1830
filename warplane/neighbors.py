"""Neighbour search: ``wp.HashGrid`` sizing for a periodic box and a Verlet list with a skin.

The list holds, for every particle, all particles of the same replica within
r_list = cutoff + skin (minimum image).  It stays valid while no particle has moved more than
skin/2 since the build; the step kernel raises the one-element ``rebuild`` flag when that happens
and the list is rebuilt before the next force evaluation.

HashGrid cell indices wrap modulo the grid dimension, so the periodic box is exact only when
dims * cell_width == L: we use dims = floor(L / r_list), cell_width = L / dims (>= r_list), and
require dims >= 3 so that a query never visits the same cell twice.
Replicas share one grid through HashGrid groups (group = replica index).
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .kernels import ST_MAXCOUNT, ST_OVERFLOW

__all__ = ["NeighborList", "grid_dims"]


def grid_dims(L: float, r_list: float) -> tuple[int, float]:
    """(dims, cell_width) with dims * cell_width == L and cell_width >= r_list."""
    dims = int(math.floor(L / r_list))
    if dims < 3:
        raise ValueError(f"box side L = {L:g} is too small for the neighbour radius "
                         f"(cut-off + skin = {r_list:g}): need L >= {3 * r_list:.4g}; use a smaller skin "
                         "or a larger box")
    return dims, L / dims


class NeighborList:
    """Verlet list with a skin, rebuilt from a grouped ``wp.HashGrid``."""

    def __init__(self, kernels, n_total: int, L: float, cutoff: float, skin: float, groups: wp.array,
                 density: float, device: str, capacity: int | None = None):
        if not (isinstance(skin, (int, float)) and not isinstance(skin, bool) and 0.0 <= skin <= cutoff * 2):
            raise ValueError(f"skin must be a number in [0, {2 * cutoff:g}] (twice the cut-off), got {skin!r}")
        self.k = kernels
        self.device = device
        self.n_total = n_total
        self.L = float(L)
        self.cutoff = float(cutoff)
        self.skin = float(skin)
        self.r_list = self.cutoff + self.skin
        self.dims, self.cell_width = grid_dims(self.L, self.r_list)
        self.groups = groups
        self.grid = wp.HashGrid(self.dims, self.dims, 1, device=device, dtype=kernels.dtype)
        self.grid.reserve(n_total)
        if capacity is None:
            capacity = int(math.ceil(math.pi * self.r_list ** 2 * max(density, 0.5) * 2.0)) + 8
        self.capacity = int(capacity)
        self.nbr = wp.zeros((n_total, self.capacity), dtype=int, device=device)
        self.count = wp.zeros(n_total, dtype=int, device=device)
        self.x_build = wp.zeros(n_total, dtype=kernels.vec3, device=device)
        self.builds = 0

    def grow(self, needed: int) -> None:
        """Enlarge the per-particle capacity to hold ``needed`` neighbours (plus head-room)."""
        self.capacity = int(needed * 1.25) + 4
        self.nbr = wp.zeros((self.n_total, self.capacity), dtype=int, device=self.device)

    def launch_build(self, x: wp.array, rebuild: wp.array, status: wp.array) -> None:
        """Build the grid and the list at positions ``x`` (kernels only: capturable in a CUDA graph)."""
        self.grid.build(x, self.cell_width, groups=self.groups)
        wp.launch(self.k.build_list, dim=self.n_total,
                  inputs=[self.grid.id, x, self.groups, self.k.dtype(self.L), self.k.dtype(self.r_list),
                          self.nbr, self.count, self.x_build, status], device=self.device)
        wp.launch(self.k.clear_rebuild, dim=1, inputs=[rebuild], device=self.device)

    def build(self, x: wp.array, rebuild: wp.array, status: wp.array) -> None:
        """Build now and make sure nothing overflowed (synchronises with the device)."""
        while True:
            self.launch_build(x, rebuild, status)
            self.builds += 1
            st = status.numpy()
            if not st[ST_OVERFLOW]:
                return
            self.grow(int(st[ST_MAXCOUNT]))
            reset = np.array(st)
            reset[ST_OVERFLOW] = 0
            status.assign(reset)
