"""The replica-block kernel: one CUDA thread block (or cluster of blocks) a replica, many steps a launch.

:func:`get_block_kernel` compiles ``run_blocks`` for a block size, a cluster size and a register
budget: every replica runs ``steps`` velocity-Verlet steps in its own block or cluster, with the
``step`` kernel's arithmetic per particle (``pair_force`` of :mod:`.forces`, ``integrate`` of
:mod:`.integrate`: the same trajectory, bit for bit), the exact rebuild test after every step, and its
own list rebuilt inside the block (``bin_one``, ``row_from_cells`` of :mod:`.neighbors`) when a
particle crossed it.  A replica's threads synchronise with :func:`block_sync` or, on a cluster,
:func:`cluster_sync` (and :func:`block_sync_or` / :func:`cluster_flag` for the rebuild flag); replicas
never wait for one another.  When to take this path and with which sizes is the host's
(:mod:`warplane.plan`, :mod:`warplane.steppers.blocks`).
"""


import functools

import warp as wp

from .access import _VEC2_ACCESS
from .forces import _row_funcs, _types
from .integrate import _integrate_funcs
from .neighbors import _neighbor_funcs

__all__ = ["get_block_kernel", "block_sync", "cluster_sync", "block_sync_or", "cluster_flag"]


@wp.func_native("""
#if defined(__CUDA_ARCH__)
__syncthreads();
#endif
""")
def block_sync():
    """Barrier of the CUDA thread block (``__syncthreads``: every thread of the block waits, and the
    global-memory writes made before it are visible to all of the block's threads after it).  A no-op
    on the CPU, where a replica of :func:`get_block_kernel` is one thread."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__) && (__CUDA_ARCH__ >= 900)
asm volatile("barrier.cluster.arrive.release;" ::: "memory");
asm volatile("barrier.cluster.wait.acquire;" ::: "memory");
#elif defined(__CUDA_ARCH__)
__syncthreads();
#endif
""")
def cluster_sync():
    """Barrier of a CUDA thread-block cluster (sm_90: ``barrier.cluster`` arrive with release, wait
    with acquire semantics, so that the writes of every block of the cluster before it are visible to
    all of the cluster's threads after it).  A no-op on the CPU."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return __syncthreads_or(pred);
#else
return pred;
#endif
""")
def block_sync_or(pred: int) -> int:
    """Barrier of the CUDA thread block that also returns 1 if ``pred`` is non-zero for any of its
    threads, else 0 (``__syncthreads_or``: no memory round trip).  On the CPU, where a replica of
    :func:`get_block_kernel` is one thread: ``pred`` != 0."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
__shared__ int warplane_flags[3];
if (op == 0)
    return warplane_flags[slot];
if (op == 1) {
    warplane_flags[slot] = 0;
    return 0;
}
#if (__CUDA_ARCH__ >= 900)
if (c > 1) {
    const unsigned int a = static_cast<unsigned int>(__cvta_generic_to_shared(&warplane_flags[slot]));
    for (int rank = 0; rank < c; ++rank) {
        unsigned int ra;
        asm volatile("mapa.shared::cluster.u32 %0, %1, %2;" : "=r"(ra) : "r"(a), "r"(rank));
        asm volatile("st.shared::cluster.u32 [%0], %1;" :: "r"(ra), "r"(1) : "memory");
    }
    return 0;
}
#endif
warplane_flags[slot] = 1;
return 0;
#else
return 0;
#endif
""")
def cluster_flag(op: int, slot: int, c: int) -> int:
    """The replica blocks' rebuild flags in shared memory, three slots a block (CUDA; on the CPU, where
    a replica is one thread and no cluster is used, 0): ``op`` 0 reads this block's ``slot``, 1 clears
    it, 2 raises it in every block of the thread's cluster of ``c`` blocks (sm_90 distributed shared
    memory, ``mapa`` + ``st.shared::cluster``, visible after the next cluster barrier:
    :func:`cluster_sync`'s release / acquire)."""
    ...


def get_block_kernel(k, block_dim: int, cluster: int = 1, regs: int = 0, by_tag: bool = False):
    """The replica-block kernel ``run_blocks`` of kernels ``k`` (:func:`warplane.kernels.get_kernels`),
    compiled for CUDA thread blocks of ``block_dim`` threads (``__launch_bounds__``) and, for
    ``cluster`` > 1, clusters of that many blocks (one replica a cluster, synchronised with
    :func:`cluster_sync`); cached.

    ``regs`` > 0 compiles the kernel with ``__maxnreg__(regs)`` (registers a thread,
    at most 65536 / block_dim) instead of ``__launch_bounds__(block_dim)``.  ``by_tag``: the rows
    rebuilt in the kernel are sorted by the particles' tags (particles sorted in memory,
    :mod:`warplane.sorting`)."""
    if regs and not 0 < regs <= 65536 // block_dim:
        raise ValueError(f"regs must be in 1..{65536 // block_dim} for {block_dim} threads a block, got {regs}")
    return _block_kernel(k.dtype, k.block_energy_force, int(block_dim), int(cluster), int(regs), bool(by_tag))


@functools.cache
def _block_kernel(dtype, energy_force, block_dim: int, cluster: int, regs: int = 0, by_tag: bool = False):
    """``run_blocks`` of one precision, pair function, block size, cluster size and register budget."""
    sync = cluster_sync if cluster > 1 else block_sync
    _, vec2, PairParams, _ = _types(dtype)
    pos = vec2  # positions (x, y) in [0, L)
    pair_force = _row_funcs(dtype, energy_force).pair_force
    load2, _ = _VEC2_ACCESS[dtype]
    integrate = _integrate_funcs(dtype).integrate
    lists = _neighbor_funcs(dtype, by_tag)
    bin_one, row_from_cells = lists.bin_one, lists.row_from_cells

    @wp.func
    def block_rebuild(r: int, lane: int, bd: int, n: int, x: wp.array(dtype=pos), group: wp.array(dtype=int),
                      dims: int, cell_width: dtype, cell_count: wp.array(dtype=int),
                      cell_members: wp.array2d(dtype=int), L: dtype, r_list: dtype, nbr: wp.array2d(dtype=int),
                      nbr_count: wp.array(dtype=int), nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos),
                      status: wp.array(dtype=int), tag: wp.array(dtype=int), slot: wp.array(dtype=int)):
        """Replica r's Verlet list by its own block: clear its cells, bin its particles, build their
        rows (:func:`bin_one`, :func:`row_from_cells`: the same rows as the ``cells`` builder)."""
        c0 = r * dims * dims
        for c in range(c0 + lane, c0 + dims * dims, bd):
            cell_count[c] = 0
        sync()
        for i in range(r * n + lane, (r + 1) * n, bd):
            bin_one(i, x, group, dims, cell_width, cell_count, cell_members, status)
        sync()
        for i in range(r * n + lane, (r + 1) * n, bd):
            row_from_cells(i, x, group, dims, cell_width, cell_count, cell_members, L, r_list, nbr, nbr_count,
                           nbr_first, x_build, status, tag, slot)
        sync()
        return 0

    @wp.func
    def block_step(r: int, lane: int, bd: int, x: wp.array(dtype=pos), vh: wp.array(dtype=vec2),
                   species: wp.array(dtype=wp.int8), nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   V0r: dtype, a_x: dtype, a_y: dtype, n: int,
                   L: dtype, pp: PairParams, half_dt_m: dtype, dt: dtype, x_build: wp.array(dtype=pos),
                   trigger2: dtype, max_move2: dtype, max_step2: dtype, x_out: wp.array(dtype=pos),
                   image: wp.array(dtype=wp.vec2i), rflag: wp.array(dtype=int), status: wp.array(dtype=int),
                   f_acc: wp.array(dtype=vec2)):
        """One step of replica r's particles (its V0, a_x, a_y read once a launch): exactly the ``step``
        kernel's arithmetic per particle (full-row :func:`pair_force`, :func:`integrate`); returns 1 if
        one of this thread's particles crossed the list's trigger, else 0: on a cluster the caller ORs
        it over the replica at the step's barriers, in one block the crossing raises rflag[r] itself
        (:func:`run_blocks`)."""
        crossed_any = int(0)
        rslot = r  # one block: the crossing raises rflag[r] itself; a cluster: the caller ORs the returns
        if wp.static(cluster > 1):
            rslot = -1
        for i in range(r * n + lane, (r + 1) * n, bd):
            fe = pair_force(i, x, nbr, nbr_count, L, pp, f_acc)
            xi = load2(x, i)
            xn, crossed = integrate(i, vec2(fe[0], fe[1]), xi, vh, species, V0r, a_x, a_y, L, half_dt_m, dt,
                                    x_build, trigger2, max_move2, max_step2, x_out, image, rflag, rslot, status)
            if crossed:
                crossed_any = 1
        return crossed_any

    options = dict(cluster_dim=cluster) if cluster > 1 else {}
    if regs:
        options["cuda_max_registers"] = regs
    else:
        options["launch_bounds"] = block_dim

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False, **options)
    def run_blocks(x0: wp.array(dtype=pos), x1: wp.array(dtype=pos), vh: wp.array(dtype=vec2),
                   species: wp.array(dtype=wp.int8), nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   V0: wp.array(dtype=dtype), ax: wp.array(dtype=dtype), ay: wp.array(dtype=dtype), n: int,
                   L: dtype, pp: PairParams, half_dt_m: dtype, dt: dtype, x_build: wp.array(dtype=pos),
                   trigger2: dtype, max_step2: dtype, image: wp.array(dtype=wp.vec2i), rflag: wp.array(dtype=int),
                   status: wp.array(dtype=int), f_acc: wp.array(dtype=vec2), group: wp.array(dtype=int),
                   dims: int, cell_width: dtype, cell_count: wp.array(dtype=int),
                   cell_members: wp.array2d(dtype=int), r_list: dtype, nbr_first: wp.array(dtype=int), steps: int,
                   parity: int, bd: int, tag: wp.array(dtype=int), tag_slot: wp.array(dtype=int)):
        """``steps`` velocity-Verlet steps of every replica, ``bd`` threads a replica (one thread
        block, or a cluster of blocks; on the CPU bd = 1: one thread a replica), with no launch
        between steps.

        Each step is the ``step`` kernel's, particle by particle (so the trajectory is the same, bit
        for bit, up to the compiler's contraction of the same expressions); the list test is the exact
        one of a launch per step (trigger = skin/2, checked after every step) and a replica whose
        particle crossed it rebuilds its own list, in its block, before its next step.  A replica's
        threads synchronise with :func:`block_sync` (or :func:`cluster_sync`) only; replicas never
        wait for one another.  Positions
        ping-pong between x0 and x1 starting from x[parity]; the caller folds the replicas' pending
        flags into the rebuild request after the launch (``gather_rebuild``)."""
        tid = wp.tid()
        r = tid // bd
        lane = tid - r * bd
        big = dtype(1.0e30)
        V0r = V0[r]
        a_x = ax[r]
        a_y = ay[r]
        # the replica's pending rebuild.  One block: rflag[r], raised by its crossing particles
        # (integrate), read after each step's barrier and cleared when taken.  A cluster: from rflag[r] at
        # the start, then each block's OR of its threads' crossings (__syncthreads_or) raised in slot
        # s % 3 of every block's shared flags (distributed shared memory, ordered by the cluster barrier)
        # and read from its own -- no global round trip a step on the cluster barrier's critical path
        # (for one block the global read's latency is hidden by the multiprocessor's other block: the
        # shared flags measured slower there, docs/performance.md); written back to rflag[r] at the
        # end for gather_rebuild
        pend = rflag[r]
        lead = lane % wp.static(block_dim) == 0
        if wp.static(cluster > 1):
            if lead:
                cluster_flag(1, 0, 0)
                cluster_flag(1, 1, 0)
                cluster_flag(1, 2, 0)
            sync()  # every block started, its flags clear, before any block raises one
        for s in range(steps):
            par = (parity + s) % 2
            if wp.static(cluster == 1):
                pend = rflag[r]
                if pend != 0:
                    sync()  # every thread has read the flag before it is cleared
                    if lane == 0:
                        rflag[r] = 0
            if pend != 0:
                if par == 0:
                    block_rebuild(r, lane, bd, n, x0, group, dims, cell_width, cell_count, cell_members, L, r_list,
                                  nbr, nbr_count, nbr_first, x_build, status, tag, tag_slot)
                else:
                    block_rebuild(r, lane, bd, n, x1, group, dims, cell_width, cell_count, cell_members, L, r_list,
                                  nbr, nbr_count, nbr_first, x_build, status, tag, tag_slot)
            crossed = int(0)
            if par == 0:
                crossed = block_step(r, lane, bd, x0, vh, species, nbr, nbr_count, V0r, a_x, a_y, n, L, pp, half_dt_m,
                                     dt, x_build, trigger2, big, max_step2, x1, image, rflag, status, f_acc)
            else:
                crossed = block_step(r, lane, bd, x1, vh, species, nbr, nbr_count, V0r, a_x, a_y, n, L, pp, half_dt_m,
                                     dt, x_build, trigger2, big, max_step2, x0, image, rflag, status, f_acc)
            if wp.static(cluster > 1):
                slot = s % 3
                b = block_sync_or(crossed)  # every thread of the block calls it (a barrier)
                if b != 0 and lead:
                    cluster_flag(2, slot, wp.static(cluster))  # into every block of the cluster
                if lead:
                    cluster_flag(1, (s + 1) % 3, 0)  # the next step's slot: last read two barriers ago
                sync()
                pend = cluster_flag(0, slot, 0)
            else:
                sync()
        if wp.static(cluster > 1):
            if lane == 0:
                rflag[r] = pend

    # the tile allocator's per-thread table has WP_TILE_BLOCK_DIM entries: the module's default block_dim
    # (256) would be too few for a launch of more threads per block compiled ahead of time
    run_blocks.module.options["block_dim"] = block_dim
    return run_blocks
