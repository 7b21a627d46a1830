"""Neighbour search: ``wp.HashGrid`` sizing for a periodic box and a Verlet list with a skin.

The list holds, for every particle, all particles of the same replica within
r_list = cutoff + skin (minimum image), each row sorted by the particles' tags (``order``: the tag of
each slot and the slot of each tag, :mod:`warplane.sorting`).  It stays valid while no particle has moved more than
skin/2 since the build; the step kernel raises the one-element ``rebuild`` flag when that happens
and the list is rebuilt before the next force evaluation.

HashGrid cell indices wrap modulo the grid dimension, so the periodic box is exact only when
dims * cell_width == L: we use dims = floor(L / r_list), cell_width = L / dims (>= r_list), and
require dims >= 3 so that a query never visits the same cell twice.
Replicas share one grid through HashGrid groups (group = replica index).

Two builders fill the same list (same neighbour sets, possibly in another order):
``"hashgrid"`` queries a ``wp.HashGrid``, ``"cells"`` bins particles into the same dims x dims cells
with atomics and scans the 3 x 3 surrounding cells.  ``"cells"`` uses kernels only, so it can run
inside a conditional node of a CUDA graph (``HashGrid.build`` allocates memory, which a conditional
graph body may not do) and inside the replica blocks (:mod:`warplane.steppers.blocks`); it is the default on
every device (on the CPU its build takes about half the hashgrid builder's time, docs/performance.md).
Rows are sorted, so both give the same trajectory, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .limits import MAX_ARRAY_BYTES, cell_capacity, list_capacity
from .kernels import ST_CELL_MAXCOUNT, ST_CELL_OVERFLOW, ST_MAXCOUNT, ST_OVERFLOW

__all__ = ["NeighborList", "check_int_array", "grid_dims", "row_first"]


def row_first(nbr, count) -> np.ndarray:
    """Host twin of ``kernels.row_first`` for every particle: in row i of ``nbr`` (shape
    (capacity, n), column i) the number of leading entries j < i among its first ``count[i]``,
    i.e. where the j > i part of a sorted row starts (int32, shape (n,))."""
    nbr = np.asarray(nbr)
    count = np.asarray(count)
    cap, n = nbr.shape
    lead = (nbr < np.arange(n)[None, :]) & (np.arange(cap)[:, None] < np.minimum(count, cap)[None, :])
    return np.cumprod(lead, axis=0).sum(axis=0).astype(np.int32)


def check_int_array(name: str, shape: tuple[int, int]) -> None:
    """RuntimeError if an int32 array of ``shape`` would exceed :data:`warplane.limits.MAX_ARRAY_BYTES`:
    the CUDA kernels address the list and cell arrays with 32-bit byte offsets (``kernels.ldi2``), and
    warplane.limits sizes a run so that they fit with one growth step; a list that must grow beyond it
    stops the run here, before anything is allocated, instead of addressing memory it does not own."""
    nbytes = 4 * int(shape[0]) * int(shape[1])
    if nbytes > MAX_ARRAY_BYTES:
        raise RuntimeError(f"the {name} needs {shape[0]} x {shape[1]} int32 entries ({nbytes} bytes), beyond "
                           f"the {MAX_ARRAY_BYTES}-byte limit of an array: the state is far denser than the run "
                           "was sized for (see warplane.limits); use fewer replicas a batch or a smaller box")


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

    BUILDERS = ("hashgrid", "cells")

    def __init__(self, kernels, n_total: int, L: float, cutoff: float, skin: float, groups: wp.array,
                 density: float, device: str, capacity: int | None = None, builder: str | None = None,
                 n_groups: int = 1, order: tuple[wp.array, wp.array] | None = None):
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
        if builder is None:
            builder = "cells"
        if builder not in self.BUILDERS:
            raise ValueError(f"neighbour-list builder must be one of {self.BUILDERS}, got {builder!r}")
        self.builder = builder
        self.groups = groups
        self.n_groups = int(n_groups)
        if order is None:  # the particles' tags and the slots of the tags (warplane.sorting): the identity
            ident = np.arange(n_total, dtype=np.int32)
            order = (wp.array(ident, dtype=int, device=device), wp.array(ident, dtype=int, device=device))
        self.tag, self.slot = order
        self.by_tag = False  # True: the builders sort rows by tag (kernels.by_tag), DeviceState.set_by_tag
        if builder == "hashgrid":
            self.grid = wp.HashGrid(self.dims, self.dims, 1, device=device, dtype=kernels.dtype)
            self.grid.reserve(n_total)
            self.x3 = wp.zeros(n_total, dtype=kernels.vec3, device=device)  # the grid's points, z = 0
        else:
            self.cell_capacity = cell_capacity(self.cell_width, density)
            check_int_array("cell list", (self.n_groups * self.dims ** 2, self.cell_capacity))
            self.cell_count = wp.zeros(self.n_groups * self.dims ** 2, dtype=int, device=device)
            self.cell_members = wp.zeros((self.n_groups * self.dims ** 2, self.cell_capacity), dtype=int,
                                         device=device)
        if capacity is None:
            capacity = list_capacity(self.r_list, density)
        self.capacity = int(capacity)
        check_int_array("neighbour list", (self.capacity, n_total))
        self.nbr = wp.zeros((self.capacity, n_total), dtype=int, device=device)
        self.count = wp.zeros(n_total, dtype=int, device=device)
        self.first = wp.zeros(n_total, dtype=int, device=device)  # position of the first j > i in row i
        self.x_build = wp.zeros(n_total, dtype=kernels.pos, device=device)
        self.builds = 0
        # the cells build as one thread looping over the particles (CPU); False: a thread per particle,
        # the CUDA kernels (the same rows; tests run them on the CPU this way)
        self.serial_build = device == "cpu"

    def grow(self, status_host: np.ndarray) -> None:
        """Enlarge whatever overflowed (per-particle list or per-cell capacity), with head-room."""
        if status_host[ST_OVERFLOW]:
            capacity = int(status_host[ST_MAXCOUNT] * 1.25) + 4
            check_int_array("neighbour list", (capacity, self.n_total))
            self.capacity = capacity
            self.nbr = wp.zeros((self.capacity, self.n_total), dtype=int, device=self.device)
        if status_host[ST_CELL_OVERFLOW]:
            cell_cap = int(status_host[ST_CELL_MAXCOUNT] * 1.25) + 4
            check_int_array("cell list", (self.cell_count.shape[0], cell_cap))
            self.cell_capacity = cell_cap
            self.cell_members = wp.zeros((self.cell_count.shape[0], self.cell_capacity), dtype=int,
                                         device=self.device)

    def launch_build(self, x: wp.array, rebuild: wp.array, status: wp.array) -> None:
        """Build the list at positions ``x`` and clear the rebuild request (no host synchronisation)."""
        d = self.k.dtype
        rows_k = self.k.by_tag if self.by_tag else self.k  # the row builders (bin and lift read no tags)
        if self.builder == "hashgrid":
            wp.launch(self.k.lift_positions, dim=self.n_total, inputs=[x, self.x3], device=self.device)
            self.grid.build(self.x3, self.cell_width, groups=self.groups)
            wp.launch(rows_k.build_list, dim=self.n_total,
                      inputs=[self.grid.id, x, self.groups, d(self.L), d(self.r_list),
                              self.nbr, self.count, self.first, self.x_build, status, self.tag, self.slot],
                      device=self.device)
        else:
            self.cell_count.zero_()
            cells = [x, self.groups, self.dims, d(self.cell_width), self.cell_count, self.cell_members]
            rows = [d(self.L), d(self.r_list), self.nbr, self.count, self.first, self.x_build, status, self.tag,
                    self.slot]
            if self.serial_build:  # CPU: one launch of one thread, no call per particle (kernels.build_cells_serial)
                wp.launch(rows_k.build_cells_serial, dim=1, inputs=cells + rows, device=self.device)
            else:
                wp.launch(self.k.bin_particles, dim=self.n_total, inputs=cells + [status], device=self.device)
                wp.launch(rows_k.build_list_cells, dim=self.n_total, inputs=cells + rows, device=self.device)
        wp.launch(self.k.clear_rebuild, dim=1, inputs=[rebuild], device=self.device)

    def build(self, x: wp.array, rebuild: wp.array, status: wp.array) -> None:
        """Build now and make sure nothing overflowed (synchronises with the device)."""
        while True:
            self.launch_build(x, rebuild, status)
            self.builds += 1
            st = status.numpy()
            if not (st[ST_OVERFLOW] or st[ST_CELL_OVERFLOW]):
                return
            self.grow(st)
            reset = np.array(st)
            reset[ST_OVERFLOW] = reset[ST_CELL_OVERFLOW] = 0
            status.assign(reset)
