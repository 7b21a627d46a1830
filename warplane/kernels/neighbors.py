"""The kernel side of the Verlet list: the ``hashgrid`` and ``cells`` builders and their row functions.

The host side (when to build, capacities, growth after an overflow) is :mod:`warplane.neighbors`.
Every builder fills, for each particle i, row i of ``nbr[k, i]`` with every j != i of its replica
within r_list (minimum image), sorted by the particles' tags (``tag[j]``, the original index of the
particle in slot j, :mod:`warplane.sorting`; the slot index itself until a spatial sort): the force
sums then run over the same particles in the same order whatever the build time, the builder or the
slots the particles sit in, so a sorted run keeps the unsorted run's trajectory bit for bit.  Rows
hold slots: a row's slots are turned into tags, sorted (:func:`sort_row`) and turned back through
``slot`` (the inverse map, ``slot[tag[j]] = j``) by :func:`finish_row`.  Also stored: the row's
count, the position of its first neighbour of a larger tag (``nbr_first``, where the CPU's pair-once
sum starts) and the particle's position at the build
(``x_build``, for the rebuild test); a row or cell past its capacity is counted, not stored, and
reported in the status array (ST_OVERFLOW, ST_CELL_OVERFLOW and their max counts).

* ``hashgrid``: :func:`lift_positions` (the vec3 points ``wp.HashGrid`` takes), then
  :func:`build_list`, a thread per particle.
* ``cells`` (kernels only, so that it can run inside a conditional CUDA-graph node: HashGrid.build
  allocates memory, which a conditional graph body may not do): :func:`bin_particles` then
  :func:`build_list_cells`, a thread per particle (:func:`bin_one`, :func:`row_from_cells`; the
  replica blocks call these two inside their kernel); on the CPU :func:`build_cells_serial`, one
  thread testing each pair once.
"""


import functools
import types

import warp as wp

from .access import _VEC2_ACCESS, ldi, ldi2, sti, sti2
from .forces import _types
from .status import ST_CELL_MAXCOUNT, ST_CELL_OVERFLOW, ST_MAXCOUNT, ST_OVERFLOW

__all__ = ["row_first", "sort_by_tag", "sort_row", "wrap_cell"]


@wp.func
def sort_row(nbr: wp.array2d(dtype=int), i: int, start: int, count: int):
    """Insertion sort of particle i's neighbours at row positions [start, count) by index (start
    0: the whole row).  The force sum then runs over j in increasing order whatever the build time
    or builder, so trajectories do not depend on the rebuild schedule (bitwise), nor on the
    replica batch."""
    m = wp.min(count, nbr.shape[0])
    for a in range(start + 1, m):
        key = ldi2(nbr, a, i)
        b = a - 1
        while b >= start:
            nb = ldi2(nbr, b, i)
            if nb <= key:
                break
            sti2(nbr, b + 1, i, nb)
            b -= 1
        sti2(nbr, b + 1, i, key)


@wp.func
def sort_by_tag(nbr: wp.array2d(dtype=int), i: int, start: int, count: int, ti: int, tag: wp.array(dtype=int),
                slot: wp.array(dtype=int)):
    """Sort the slots at positions [start, count) of particle i's row by their tags (:func:`sort_row`
    on the tags, then back to slots through ``slot``); returns the position of the row's first
    entry whose tag exceeds ``ti`` (i's tag: the row's length if none)."""
    m = wp.min(count, nbr.shape[0])
    for k in range(start, m):
        sti2(nbr, k, i, ldi(tag, ldi2(nbr, k, i)))
    sort_row(nbr, i, start, count)
    first = m
    for k in range(m - 1, start - 1, -1):
        tk = ldi2(nbr, k, i)
        if tk > ti:
            first = k
        sti2(nbr, k, i, ldi(slot, tk))
    return first


@wp.func
def wrap_cell(c: int, dims: int):
    """A cell coordinate c in [-1, dims] wrapped into [0, dims) (periodic): (c + dims) % dims with
    two selects instead of an integer division."""
    return wp.where(c < 0, c + dims, wp.where(c >= dims, c - dims, c))


@wp.func
def row_first(i: int, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int)):
    """The position in i's row (sorted by index) of its first neighbour j > i (the row's length if none)."""
    m = wp.min(ldi(nbr_count, i), nbr.shape[0])
    first = int(0)
    while first < m and ldi2(nbr, first, i) < i:
        first += 1
    return first


@functools.cache
def _neighbor_funcs(dtype, by_tag: bool = False):
    """The list builders of one precision: a namespace of the row functions ``append_near``,
    ``add_candidate``, ``finish_row``, ``bin_one``, ``row_from_cells`` and the kernels
    ``lift_positions``, ``build_list``, ``bin_particles``, ``build_list_cells``, ``build_cells_serial``."""
    vec3, vec2, PairParams, min_image = _types(dtype)
    load2, store2 = _VEC2_ACCESS[dtype]
    pos = vec2  # positions (x, y) in [0, L)
    suffix = "_by_tag" if by_tag else ""  # one Warp function or kernel name a variant

    def named(f):
        f.__name__ = f.__qualname__ = f.__name__ + suffix
        return f

    def func(f):
        return wp.func(named(f))

    def kernel(f):
        return wp.kernel(module="unique", enable_backward=False)(named(f))

    @func
    def append_near(i: int, xi: pos, j: int, xj: pos, valid: bool, L: dtype, r2max: dtype,
                    nbr: wp.array2d(dtype=int), c: int):
        """Append j (its position ``xj`` already gathered) to i's row if ``valid`` and j != i is within
        the list radius; returns the new count (which may exceed the row capacity: the excess is
        counted, not stored)."""
        if valid and j != i:
            dx = min_image(xi[0] - xj[0], L)
            dy = min_image(xi[1] - xj[1], L)
            if dx * dx + dy * dy < r2max:
                if c < nbr.shape[0]:
                    sti2(nbr, c, i, j)
                return c + 1
        return c

    @func
    def add_candidate(i: int, xi: pos, j: int, x: wp.array(dtype=pos), L: dtype, r2max: dtype,
                      nbr: wp.array2d(dtype=int), c: int):
        """:func:`append_near` of particle j, gathered here."""
        return append_near(i, xi, j, load2(x, j), True, L, r2max, nbr, c)

    @func
    def finish_row(i: int, xi: pos, c: int, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int),
                   tag: wp.array(dtype=int), slot: wp.array(dtype=int)):
        """Sort the row (by tag, :func:`sort_by_tag`, in the ``by_tag`` variant; else by index, which is
        the same order while the tags are the identity), store its count, the position of its first
        neighbour of a larger tag than i's and the reference position, report an overflow."""
        nbr_count[i] = c
        if wp.static(by_tag):
            nbr_first[i] = sort_by_tag(nbr, i, 0, c, ldi(tag, i), tag, slot)
        else:
            sort_row(nbr, i, 0, c)
            nbr_first[i] = row_first(i, nbr, nbr_count)
        x_build[i] = xi
        if c > nbr.shape[0]:   # the max count is read only after an overflow (NeighborList.grow)
            status[ST_OVERFLOW] = 1
            wp.atomic_max(status, ST_MAXCOUNT, c)
        return 0

    @kernel
    def lift_positions(x: wp.array(dtype=pos), x3: wp.array(dtype=vec3)):
        """x3[i] = (x, y, 0): the points ``wp.HashGrid.build`` takes."""
        i = wp.tid()
        xi = x[i]
        x3[i] = vec3(xi[0], xi[1], dtype(0.0))

    @kernel
    def build_list(grid: wp.uint64, x: wp.array(dtype=pos), group: wp.array(dtype=int), L: dtype,
                   r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int),
                   tag: wp.array(dtype=int), slot: wp.array(dtype=int)):
        """Verlet list nbr[k, i]: every j != i of the same replica within r_list (minimum image)."""
        tid = wp.tid()
        i = wp.hash_grid_point_id(grid, tid)
        xi = x[i]
        g = group[i]
        c = int(0)
        r2max = r_list * r_list
        q = wp.hash_grid_query(grid, vec3(xi[0], xi[1], dtype(0.0)), r_list, g)
        j = int(0)
        while wp.hash_grid_query_next(q, j):
            c = add_candidate(i, xi, j, x, L, r2max, nbr, c)
        finish_row(i, xi, c, nbr, nbr_count, nbr_first, x_build, status, tag, slot)

    @func
    def bin_one(i: int, x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), status: wp.array(dtype=int)):
        """Append particle i to its cell (cell_count must be zero before).  Cell indices are clamped:
        inside a captured CUDA block that blew up (the block is then redone or reported) positions run
        far outside [0, L), and an unclamped index would write outside the cell arrays."""
        xi = load2(x, i)
        cx = wp.clamp(int(xi[0] / cell_width), 0, dims - 1)
        cy = wp.clamp(int(xi[1] / cell_width), 0, dims - 1)
        c = (ldi(group, i) * dims + cy) * dims + cx
        slot = wp.atomic_add(cell_count, c, 1)
        if slot < cell_members.shape[1]:
            sti2(cell_members, c, slot, i)
        else:   # the max is read only after an overflow (NeighborList.grow)
            status[ST_CELL_OVERFLOW] = 1
            wp.atomic_max(status, ST_CELL_MAXCOUNT, slot + 1)
        return 0

    @func
    def row_from_cells(i: int, x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                       cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: dtype,
                       r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                       nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int),
                       tag: wp.array(dtype=int), slot: wp.array(dtype=int)):
        """Particle i's row of the Verlet list from the 3 x 3 surrounding cells (periodic)."""
        xi = load2(x, i)
        cx = wp.clamp(int(xi[0] / cell_width), 0, dims - 1)
        cy = wp.clamp(int(xi[1] / cell_width), 0, dims - 1)
        base = ldi(group, i) * dims * dims
        ccap = cell_members.shape[1]
        r2max = r_list * r_list
        c = int(0)
        for oy in range(-1, 2):
            yy = wrap_cell(cy + oy, dims)
            for ox in range(-1, 2):
                xx = wrap_cell(cx + ox, dims)
                cell = base + yy * dims + xx
                m = wp.min(ldi(cell_count, cell), ccap)
                # four members at a time, all four gathered before any is appended: a store into the
                # row between two gathers would keep the compiler from issuing the next gather early
                # (latency-bound on GPUs).  Slots past the cell's count (clamped into the array: a
                # stale index or 0, never out of range) are gathered but not appended, so the row
                # gets the same candidates in the same order as one member at a time.
                for s in range(0, m, 4):
                    j0 = ldi2(cell_members, cell, s)
                    j1 = ldi2(cell_members, cell, wp.min(s + 1, ccap - 1))
                    j2 = ldi2(cell_members, cell, wp.min(s + 2, ccap - 1))
                    j3 = ldi2(cell_members, cell, wp.min(s + 3, ccap - 1))
                    x0 = load2(x, j0)
                    x1 = load2(x, j1)
                    x2 = load2(x, j2)
                    x3 = load2(x, j3)
                    c = append_near(i, xi, j0, x0, True, L, r2max, nbr, c)
                    c = append_near(i, xi, j1, x1, s + 1 < m, L, r2max, nbr, c)
                    c = append_near(i, xi, j2, x2, s + 2 < m, L, r2max, nbr, c)
                    c = append_near(i, xi, j3, x3, s + 3 < m, L, r2max, nbr, c)
        finish_row(i, xi, c, nbr, nbr_count, nbr_first, x_build, status, tag, slot)
        return 0

    @kernel
    def bin_particles(x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                      cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int),
                      status: wp.array(dtype=int)):
        """Append each particle to its cell (:func:`bin_one`)."""
        bin_one(wp.tid(), x, group, dims, cell_width, cell_count, cell_members, status)

    @kernel
    def build_list_cells(x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                         cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: dtype,
                         r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                         nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int),
                         tag: wp.array(dtype=int), slot: wp.array(dtype=int)):
        """Verlet list nbr[k, i] from the 3 x 3 surrounding cells (periodic), same result set as build_list."""
        row_from_cells(wp.tid(), x, group, dims, cell_width, cell_count, cell_members, L, r_list, nbr, nbr_count,
                       nbr_first, x_build, status, tag, slot)

    @kernel
    def build_cells_serial(x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                           cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: dtype,
                           r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                           nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos),
                           status: wp.array(dtype=int), tag: wp.array(dtype=int), slot: wp.array(dtype=int)):
        """The CPU cell-list build in one launch of ONE thread (dim = 1), each pair tested once.

        Bins the particles (:func:`bin_one`, in tag order, so each cell lists its members in
        increasing tag), then visits them in tag order: i tests only the candidates j of a larger tag
        in its 3 x 3 cells (each cell's tail, scanned from its end down to the first tag <= i's, so
        the others cost one comparison a cell, not one each), appends the close ones to its own row
        (sorted by tag, :func:`sort_by_tag`) and then itself to each of their rows.  Row j thus
        receives its entries of smaller tags in increasing tag order before j's own turn, which
        appends the larger-tag part behind them: every row comes out sorted by tag, with the same
        entries as :func:`build_list_cells` and ``build_list`` (the distance test is symmetric in i, j
        exactly), and the start of its larger-tag part (``nbr_first``) is known without a scan.  Half
        the distance tests of a per-particle build (the builders' :func:`add_candidate`) and a quarter
        of its sorting.  Counts past the capacity are counted, not stored, and reported as an
        overflow, as :func:`finish_row` does (the caller grows the list and builds again)."""
        n = x.shape[0]
        cap = nbr.shape[0]
        ccap = cell_members.shape[1]
        r2max = r_list * r_list
        for t in range(n):
            i = t
            if wp.static(by_tag):
                i = ldi(slot, t)
            bin_one(i, x, group, dims, cell_width, cell_count, cell_members, status)
            sti(nbr_count, i, 0)
        for t in range(n):
            i = t
            if wp.static(by_tag):
                i = ldi(slot, t)
            xi = load2(x, i)
            c0 = ldi(nbr_count, i)  # the entries of smaller tags, appended in increasing tag by the particles before i
            c = c0
            cx = wp.clamp(int(xi[0] / cell_width), 0, dims - 1)
            cy = wp.clamp(int(xi[1] / cell_width), 0, dims - 1)
            base = ldi(group, i) * dims * dims
            for oy in range(-1, 2):
                yy = wrap_cell(cy + oy, dims)
                for ox in range(-1, 2):
                    xx = wrap_cell(cx + ox, dims)
                    cell = base + yy * dims + xx
                    # the cell's members are in tag order (binned in tag order above): those of a
                    # larger tag than i's are its tail, scanned from the end down to the first tag <= t
                    s = wp.min(ldi(cell_count, cell), ccap) - 1
                    while s >= 0:
                        j = ldi2(cell_members, cell, s)
                        tj = j
                        if wp.static(by_tag):
                            tj = ldi(tag, j)
                        if tj <= t:
                            break
                        c = add_candidate(i, xi, j, x, L, r2max, nbr, c)
                        s -= 1
            if wp.static(by_tag):
                sort_by_tag(nbr, i, c0, c, t, tag, slot)
            else:
                sort_row(nbr, i, c0, c)
            sti(nbr_count, i, c)
            sti(nbr_first, i, wp.min(c0, cap))
            for k in range(c0, wp.min(c, cap)):
                j = ldi2(nbr, k, i)
                cj = ldi(nbr_count, j)
                if cj < cap:
                    sti2(nbr, cj, j, i)
                sti(nbr_count, j, cj + 1)
        for i in range(n):
            c = ldi(nbr_count, i)
            store2(x_build, i, load2(x, i))
            if c > cap:
                status[ST_OVERFLOW] = 1
                wp.atomic_max(status, ST_MAXCOUNT, c)

    return types.SimpleNamespace(append_near=append_near, add_candidate=add_candidate, finish_row=finish_row,
                                 bin_one=bin_one, row_from_cells=row_from_cells, lift_positions=lift_positions,
                                 build_list=build_list, bin_particles=bin_particles,
                                 build_list_cells=build_list_cells, build_cells_serial=build_cells_serial)
