"""The replica-block path of the engine's step loop: one CUDA thread block (or cluster of blocks)
a replica, many steps a launch.

A launch of :func:`warplane.kernels.get_block_kernel` advances every replica by a whole chunk of
steps (:func:`launch_steps`, 5000 by default, or ``graph_block`` where it is given): each replica
runs in one thread block, or in a cluster of up to MAX_CLUSTER blocks (16 for up to four replicas)
when there are fewer replicas than multiprocessors (:func:`cluster_size`), whose threads share its particles; between steps they synchronise
(``__syncthreads`` or the sm_90 cluster barrier) and never wait for another replica.  A replica's
positions, rows and velocities stay in the caches of the multiprocessors that run it, and there is no
launch, graph node or conditional node per step.
On CUDA a block can also keep its replica's positions in shared memory (:data:`SMEM`, off by default:
measured slower, :func:`smem_plan`; 51 kB a copy at N = 6400 in float32), and the force loop then
gathers the neighbours' positions from there instead of from global memory.  In "push" mode each new
position is stored into the other of two copies in every block of the cluster as it is computed (sm_90
distributed shared memory); in "copy" mode one copy is refilled from global memory after each step's
barrier.  The positions in global memory are written as before (rebuilds and the host read them).
The neighbour list is tested after every step with the exact criterion of the CPU path (trigger =
skin/2, no unchecked steps); a replica whose particle crossed it rebuilds its own list, inside its
block, with the ``cells`` builder's functions, before its next step.

Per particle the step is the ``step`` kernel's arithmetic (the same ``wp.func`` functions), and
trajectories do not depend on when lists are rebuilt (rows are sorted), so this path and the graph
path of :mod:`warplane.graphs` give the same trajectory (tests/test_cuda.py checks it bit for bit);
only speed differs.  ``step_path = "auto"`` takes it on CUDA from :data:`MIN_REPLICAS` replicas on
(1: it is faster than the graph path from one system on, docs/performance.md, 2026-12-24 and 25).  A chunk is redone from its saved start after a list or cell overflow
(with grown arrays), as a graph block is.

:class:`ReplicaBlocks` is a part of :class:`warplane.engine.Engine` (one of its bases); it works on
the engine's arrays.
"""

from __future__ import annotations

import os

import warp as wp

from .kernels import ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, get_block_kernel
from .validation import require_choice

__all__ = ["ReplicaBlocks", "BLOCK_DIM", "LAUNCH_STEPS", "MAX_BLOCK_DIM", "MAX_CLUSTER", "MAX_NONPORTABLE_CLUSTER",
           "MIN_REPLICAS", "NONPORTABLE_REPLICAS", "SMEM", "STEP_PATHS", "block_registers", "block_size",
           "choose_step_path", "cluster_size", "launch_steps", "smem_plan"]

#: Most threads a block on CUDA: 1024 (H200, 2026-12-24, SCAN=1 benchmarks/blocks_check.sh: 64 x 6400 replicas
#: 21.8-24.0 µs/step against 27.3-28.3 at 512 and 44.2 at 256; 256 replicas 74.3-81.1 against 99.3-100.0;
#: one system 7.2-8.1 against 8.3-9.7).
MAX_BLOCK_DIM = 1024
#: Threads per block on CUDA; None: :func:`block_size` (the fewest rounds of particles a thread, with the
#: particles spread evenly over them); a number fixes it (benchmarks compare).
BLOCK_DIM = None
#: Largest portable thread-block cluster a replica runs on (8: the portable cluster size of sm_90).
MAX_CLUSTER = 8
#: Largest cluster at all: 16, a non-portable cluster size of sm_90 (H100 and H200 run it; Warp opts
#: the kernel in).  :func:`cluster_size` takes it for a few replicas (:data:`NONPORTABLE_REPLICAS`)
#: where the device can launch it (checked before the first launch; else 8), and the environment
#: variable WARPLANE_BLOCK_CLUSTER may ask for it.  Measured on an H100 (2026-12-25, 1000 steps a
#: launch, benchmarks/probe/cluster_chunk_ab.sh): one system of 6400 on 16 blocks of 416 threads
#: 3.75 µs/step against 4.31-4.32 on 8 of 800, 2 replicas 3.72-3.73 against 4.30-4.32, but 8 replicas
#: 4.61-4.63 against 4.56-4.58; 4 replicas (another call) 4.66 against 5.43.
MAX_NONPORTABLE_CLUSTER = 16
#: The most replicas :func:`cluster_size` gives clusters of MAX_NONPORTABLE_CLUSTER blocks (where they
#: fit: 4 x 16 of 132 multiprocessors).
NONPORTABLE_REPLICAS = 4
#: Steps a replica-block launch when ``graph_block`` is not given (the status is read, and a chunk
#: that went bad is replayed or redone, a launch at a time); the environment variable
#: WARPLANE_BLOCK_STEPS (a whole number >= 2) overrides it, to compare.  Each launch costs ~180 µs of
#: host work while the GPU waits (an H100, 2026-12-25, benchmarks/probe/cluster_chunk_ab.sh: one system
#: 5.03-5.07 µs/step at 200 steps a launch, 4.31-4.32 at 1000; 64 x 6400 replicas, runs of ~400
#: steps, 14.9-15.0 against 13.7-13.8; benchmarks/probe/launch_scan.sh, longer runs: one system 3.96 /
#: 3.87 / 3.78 µs/step at 1000 / 2000 / 5000 steps a launch on 16 blocks, 64 replicas 13.87 / 13.78 /
#: 13.67).  A launch's length bounds only the replay of a chunk that went bad (a step at a time) and the
#: redo after a row overflow (rare: the rows grow once); runs stop at their recorders' steps anyway.
LAUNCH_STEPS = 5000
#: Blocks a replica on CUDA; None: :func:`cluster_size` (set by benchmarks to compare, or through the
#: environment variable WARPLANE_BLOCK_CLUSTER, a power of two <= MAX_NONPORTABLE_CLUSTER; 1 turns clusters off).
CLUSTER = None
#: How a block keeps its replica's positions in shared memory for the force loop's gathers (CUDA):
#: "push" (two copies, x_{n+1} stored into every block of the cluster as it is computed), "copy" (one
#: copy, refilled from global memory after each step), False (none: the gathers read global memory), or
#: None: the first of "push", "copy" whose copies fit in a block's shared memory.  The environment
#: variable WARPLANE_BLOCK_SMEM (0, copy or push) overrides it (to compare).  False: both modes are
#: slower than the global gathers on an H100 (2026-12-24, benchmarks/smem_campaign.sh: 64 x 6400
#: replicas 27.3-28.9 µs/step against 21.9-22.1, one system 8.7-9.2 against 7.0-7.1).
SMEM = False
#: Registers a thread of the block kernel may use (``__maxnreg__``); 0: the compiler's choice under
#: ``__launch_bounds__(BLOCK_DIM)``, which depends on the kernel's code (at 1024 threads 32 registers
#: and a spill frame before session 22's grouped row build, 64 after it: benchmarks/probe/cubin_regs.py);
#: None: :func:`block_registers` chooses, 64 where the launch puts at most one block on each
#: multiprocessor anyway, 32 where it has more blocks (two a multiprocessor).  Measured on H100s
#: (2026-12-24, docs/performance.md session 22): the shipped kernel runs 64 x 6400 replicas in the same
#: time at 32 and 64 registers (18.6-18.8 µs/step), 256 replicas at 32 as before (77.9-78.6 against
#: 78.4); 64 registers paid 1.13 x only on a variant of the force loop that spilled more (since
#: reverted), and cost 15 % at 256 replicas there (two waves of blocks).  The environment variable
#: WARPLANE_BLOCK_REGS overrides it (to compare).
REGS = None
#: ``step_path = "auto"`` takes the replica blocks on CUDA from this many replicas on (None: never).
#: Measured on an H200 (2026-12-24, bench_engine.py, N = 6400 a replica, µs/step graph / blocks of 512
#: threads): 2 replicas 8.6 / 9.6, 4: 9.4 / 10.0, 8: 11.4-13.4 / 8.7-10.2, 16: 14.9-16.4 / 13.7-13.8,
#: 64: 29.4-29.7 / 26.5-27.3; with 1024 threads, 8: 11.6-12.1 / 8.2-8.4, 16: 14.1-16.1 / 12.9-13.4,
#: 64: 29.1-32.2 / 21.9-24.0, one system 7.8-8.7 / 7.2-8.1 (2 and 4 replicas not yet timed at 1024,
#: so they keep the graphs).  With blocks of :func:`block_size` (an H100, 2026-12-24 session 23, one
#: call): one system 7.01 / 5.29, 2 replicas 7.17 / 5.31, 4: 7.65 / 5.54 -- the blocks win from one
#: replica on, so "auto" takes them for every run on CUDA (since 2026-12-25, when tests/test_cuda.py
#: passed with WARPLANE_MIN_REPLICAS=1 on an H100, 33 tests; one system 5.12 µs/step there).
MIN_REPLICAS = 1
#: The engine's step paths: ``"auto"`` (blocks on CUDA for >= MIN_REPLICAS replicas when that is
#: set, else as "graph"), ``"graph"`` (captured graph blocks on CUDA, the host loop on the CPU),
#: ``"blocks"``.
STEP_PATHS = ("auto", "graph", "blocks")


def choose_step_path(path: str, device: str, replicas: int, builder: str) -> str:
    """The step path an engine takes: ``"blocks"`` or ``"graph"`` (which is the host loop on the
    CPU).  ``"auto"`` defers to the environment variable ``WARPLANE_STEP_PATH`` when it is set, and
    takes its threshold from ``WARPLANE_MIN_REPLICAS`` (a whole number >= 1) where that is set, else
    :data:`MIN_REPLICAS` (to try another threshold on a GPU without editing the code).
    ``"blocks"`` needs the ``cells`` neighbour builder (its arrays are what a block rebuilds from); on
    the CPU it runs one thread a replica (for tests: slower than the CPU's own loop)."""
    require_choice("step_path", path, STEP_PATHS)
    if path == "auto":  # a process-wide choice, e.g. for a whole sweep
        path = require_choice("environment variable WARPLANE_STEP_PATH", os.environ.get("WARPLANE_STEP_PATH", "auto"),
                              STEP_PATHS)
    if path == "auto":
        least = MIN_REPLICAS
        text = os.environ.get("WARPLANE_MIN_REPLICAS", "")
        if text:
            if not (text.isdigit() and int(text) >= 1):
                raise ValueError(f"environment variable WARPLANE_MIN_REPLICAS must be a whole number >= 1, got {text!r}")
            least = int(text)
        return ("blocks" if device != "cpu" and least is not None and replicas >= least
                and builder == "cells" else "graph")
    if path == "blocks" and builder != "cells":
        raise ValueError("step_path = 'blocks' needs neighbor_builder = 'cells' (the default), "
                         f"got {builder!r}")
    return path


def block_size(n: int, cluster: int, max_dim: int = MAX_BLOCK_DIM) -> int:
    """Threads a block for replicas of ``n`` particles on ``cluster`` blocks: each thread steps particles
    lane, lane + bd, ... (bd = threads a replica), so a replica takes rounds = ceil(n / (cluster max_dim))
    rounds; the block is then made just large enough for that many rounds (a multiple of 32, the
    warp), so that no round runs on a few warps while the rest of the replica waits at the step's
    barrier.  6400 particles on 2 blocks: 800 threads, 4 full rounds, where 1024 threads ran 3 full rounds
    and a fourth of 256 particles (8 warps of one block; the other block idle at the barrier)."""
    rounds = -(-n // (cluster * max_dim))
    per_block = -(-n // (cluster * rounds))
    return min(max_dim, 32 * -(-per_block // 32))


def cluster_size(replicas: int, sm_count: int, arch: int, nonportable: bool = True) -> int:
    """Blocks a replica: the largest power of two <= MAX_CLUSTER with replicas x blocks <= the
    multiprocessors (so that few replicas still fill the GPU), 1 below sm_90 (no clusters); for at most
    NONPORTABLE_REPLICAS replicas MAX_NONPORTABLE_CLUSTER where they fit and ``nonportable`` (the
    device can launch such clusters)."""
    if arch < 90:
        return 1
    top = MAX_NONPORTABLE_CLUSTER if nonportable and replicas <= NONPORTABLE_REPLICAS else MAX_CLUSTER
    c = 1
    while 2 * c <= top and replicas * 2 * c <= sm_count:
        c *= 2
    return c


def launch_steps() -> int:
    """Steps a replica-block launch by default: WARPLANE_BLOCK_STEPS where set, else LAUNCH_STEPS."""
    text = os.environ.get("WARPLANE_BLOCK_STEPS", "")
    if not text:
        return LAUNCH_STEPS
    if not (text.isdigit() and int(text) >= 2):
        raise ValueError(f"environment variable WARPLANE_BLOCK_STEPS must be a whole number >= 2, got {text!r}")
    return int(text)


def smem_plan(n: int, item_bytes: int, block_dim: int, max_bytes: int) -> tuple[int, str]:
    """(shared-memory slots a copy, mode) of a block: (n, "push") when two copies of a replica's n
    positions (``item_bytes`` each) fit in ``max_bytes`` beside the tile allocator's own 4 bytes a thread
    and 1 KiB of margin, else (n, "copy") when one does, else (0, "") -- as :data:`SMEM` or
    WARPLANE_BLOCK_SMEM ask."""
    env = os.environ.get("WARPLANE_BLOCK_SMEM", "")
    if env not in ("", "0", "copy", "push"):
        raise ValueError(f"environment variable WARPLANE_BLOCK_SMEM must be 0, copy or push, got {env!r}")
    want = {"": SMEM, "0": False}.get(env, env)
    if want not in (None, False, "copy", "push"):
        raise ValueError(f"warplane.blocks.SMEM must be None, False, 'copy' or 'push', got {want!r}")
    if want is False:
        return 0, ""
    fits = {m: copies * n * item_bytes + 4 * block_dim + 1024 <= max_bytes for m, copies in (("push", 2), ("copy", 1))}
    for mode in ("push", "copy"):
        if want in (None, mode) and fits[mode]:
            return n, mode
    if want == "push" and fits["copy"]:
        return n, "copy"
    return 0, ""


def block_registers(blocks: int = 0, sm_count: int = 0, block_dim: int = MAX_BLOCK_DIM) -> int:
    """The block kernel's register budget for a launch of ``blocks`` thread blocks of ``block_dim``
    threads on ``sm_count`` multiprocessors: the environment variable WARPLANE_BLOCK_REGS (a number)
    where it is set, else :data:`REGS`, which None makes min(64, 65536 / block_dim) (rounded down to a
    multiple of 8) if blocks <=
    sm_count (at most one block a multiprocessor: no registers need be left for a second one),
    min(64, 65536 / (2 block_dim)) if there are more (two blocks a multiprocessor: the compiler's
    own choice under ``__launch_bounds__`` depends on the kernel's code, 32 or 64 at 1024 threads),
    and 0 (that choice) if the launch is not known."""
    text = os.environ.get("WARPLANE_BLOCK_REGS", "")
    if not text:
        if REGS is None:
            if blocks <= 0 or sm_count <= 0:
                return 0
            return min(64, 8 * (65536 // (block_dim if blocks <= sm_count else 2 * block_dim) // 8))
        return REGS
    if not text.isdigit():
        raise ValueError(f"environment variable WARPLANE_BLOCK_REGS must be a number of registers, got {text!r}")
    return int(text)


def _env_cluster() -> int:
    text = os.environ.get("WARPLANE_BLOCK_CLUSTER", "")
    if not text:
        return 0
    if text not in {str(2 ** k) for k in range(MAX_NONPORTABLE_CLUSTER.bit_length())}:
        raise ValueError("environment variable WARPLANE_BLOCK_CLUSTER must be a power of two "
                         f"<= {MAX_NONPORTABLE_CLUSTER}, got {text!r}")
    return int(text)


class ReplicaBlocks:
    """The replica-block path of :class:`warplane.engine.Engine` (``_advance_blocks``)."""

    def _block_inputs(self, steps: int) -> list:
        p = self._params[0]
        d = self._k.dtype
        nl = self._nlist
        from .engine import MAX_STEP  # the engine's blow-up threshold (one definition)
        return [self._x[0], self._x[1], self._vh, self._species, nl.nbr, nl.count, self._V0, self._ax, self._ay,
                self._n, d(p.L), self._pair, d(0.5 * p.dt / p.mass), d(p.dt), nl.x_build,
                d((0.5 * nl.skin) ** 2), d((MAX_STEP * p.sigma) ** 2), self._image, self._rflag, self._status,
                self._f_acc, self._groups, nl.dims, d(nl.cell_width), nl.cell_count, nl.cell_members,
                d(nl.r_list), nl.first, int(steps), self._parity, self._block_dim * self._cluster]

    def _plan_blocks(self, d, cluster: int) -> None:
        """Blocks a replica, threads a block, shared-memory plan and register budget on CUDA device ``d``."""
        self._cluster = cluster
        self._block_dim = BLOCK_DIM or block_size(self._n, cluster)
        self._smem = (0, "")  # the kernel's shared-memory modes are deleted: global gathers only
        self._regs = block_registers(self._R * cluster, d.sm_count, self._block_dim)

    def _launch_blocks(self, steps: int) -> None:
        """One launch: ``steps`` steps of every replica (pending requests spread to the replicas
        before, their flags folded back into the request after)."""
        k = self._k
        dev = self._device
        if self._rflag is None:
            self._rflag = wp.zeros(self._R, dtype=int, device=dev)
            if dev == "cpu":
                self._block_dim, self._cluster, self._smem, self._regs = 1, 1, (0, ""), 0
            else:
                d = wp.get_device(dev)
                asked = CLUSTER or _env_cluster()
                self._plan_blocks(d, asked or cluster_size(self._R, d.sm_count, d.arch))
                if self._cluster > MAX_CLUSTER:  # a non-portable size: can this device launch it?
                    kernel = get_block_kernel(k, self._block_dim, self._cluster, self._regs)
                    if wp.get_cuda_max_cluster_dim(kernel, dev, block_dim=self._block_dim) < self._cluster:
                        if asked:
                            raise ValueError(f"WARPLANE_BLOCK_CLUSTER / warplane.blocks.CLUSTER = {asked}: {d.name} "
                                             f"cannot launch clusters of {asked} blocks of {self._block_dim} "
                                             f"threads; ask for at most {MAX_CLUSTER}")
                        self._plan_blocks(d, cluster_size(self._R, d.sm_count, d.arch, nonportable=False))
        bd, c = self._block_dim, self._cluster
        wp.launch(k.spread_rebuild, dim=self._R, inputs=[self._rebuild, self._rflag], device=dev)
        wp.launch(k.clear_rebuild, dim=1, inputs=[self._rebuild], device=dev)
        kernel = get_block_kernel(k, bd, c, self._regs)
        launch = {} if dev == "cpu" else {"block_dim": bd}
        wp.launch(kernel, dim=self._R * bd * c, inputs=self._block_inputs(steps), device=dev, **launch)
        wp.launch(k.gather_rebuild, dim=self._R, inputs=[self._rflag, self._rebuild], device=dev)

    def _advance_blocks(self, steps: int, chunk: int | None = None) -> None:
        """Chunks of at most ``chunk`` steps (default: graph_block where it was given, else
        :func:`launch_steps`), one launch each; the status is read
        after each chunk.  A chunk that went bad is run again a step at a time from its saved start
        (:meth:`_locate_error`), so the error is reported at its exact step, with that step's state
        left.  A chunk whose rebuild overflowed a row or a cell is redone from its saved start with
        grown arrays."""
        B = chunk or self._launch_steps or launch_steps()
        while steps > 0:
            n = min(steps, B)
            live = self._save_chunk_start()
            self._launch_blocks(n)
            status = self._status.numpy()
            overflow = bool(status[ST_OVERFLOW] or status[ST_CELL_OVERFLOW])
            if status[ST_ERROR] and not overflow:
                if n > 1:
                    self._locate_error(live, status, n, lambda k: self._advance_blocks(k, chunk=1))
                self._parity ^= 1  # the one step that went bad: its state is left, as the host loop's
                self._step += 1
                self._raise_error(int(status[ST_ERROR]), self._step, self._step)
            if overflow:
                self._grow_or_locate(live, status, n, lambda k: self._advance_blocks(k, chunk=1))
                self._redo_chunk(live, status)
                continue
            self._parity ^= n % 2
            self._step += n
            steps -= n
