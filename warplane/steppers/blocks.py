"""Replica blocks: one CUDA thread block (or cluster of blocks) a replica, many steps a launch.

A launch of :func:`warplane.kernels.get_block_kernel` advances every replica by a whole chunk of
steps (``plan.launch_steps``): each replica runs in one thread block, or in a cluster of
``plan.cluster`` blocks whose threads share its particles; between steps they synchronise
(``__syncthreads`` or the sm_90 cluster barrier) and never wait for another replica.  A replica's
positions, rows and velocities stay in the caches of the multiprocessors that run it, and there is
no launch, graph node or conditional node per step.  The neighbour list is tested after every step
with the exact criterion of the host loop (trigger = skin/2, no unchecked steps); a replica whose
particle crossed it rebuilds its own list, inside its block, with the ``cells`` builder's
functions, before its next step.

Per particle the step is the ``step`` kernel's arithmetic (the same ``wp.func`` functions), and
trajectories do not depend on when lists are rebuilt (rows are sorted), so this path and the graph
path give the same trajectory (tests/test_cuda.py checks it bit for bit); only speed differs.  On
the CPU the kernel runs one thread a replica (for tests).
"""

from __future__ import annotations

import warp as wp

from ..device_state import DeviceState
from ..kernels import ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, get_block_kernel
from ..plan import MAX_CLUSTER, Plan, block_plan
from .chunks import Chunks

__all__ = ["ReplicaBlocks"]


class ReplicaBlocks:
    """The replica-block path of a :class:`DeviceState`, launched as ``plan`` says."""

    path = "blocks"
    unsafe_blocks = 0

    def __init__(self, state: DeviceState, chunks: Chunks, plan: Plan, explicit: bool = False):
        self.s = state
        self.chunks = chunks
        self.plan = plan
        self.explicit = explicit  # a plan the user gave: a cluster the device cannot launch is an error
        self._rflag = None        # the replicas' own rebuild flags
        self._checked = False

    def invalidate(self) -> None:
        pass

    @property
    def block_dim(self) -> int:
        return 1 if self.s.device == "cpu" else self.plan.block_dim

    @property
    def cluster(self) -> int:
        return 1 if self.s.device == "cpu" else self.plan.cluster

    def _kernel(self):
        s = self.s
        if s.device == "cpu":
            return get_block_kernel(s.k, 1, 1, by_tag=s.by_tag)
        return get_block_kernel(s.k, self.plan.block_dim, self.plan.cluster, self.plan.registers, by_tag=s.by_tag)

    def _check_cluster(self) -> None:
        """A non-portable cluster size: can this device launch it?  (Else 8, or an error for a plan
        the user gave.)"""
        self._checked = True
        p = self.plan
        if self.s.device == "cpu" or p.cluster <= MAX_CLUSTER:
            return
        d = wp.get_device(self.s.device)
        if wp.get_cuda_max_cluster_dim(self._kernel(), self.s.device, block_dim=p.block_dim) >= p.cluster:
            return
        if self.explicit:
            raise ValueError(f"Plan.cluster = {p.cluster}: {d.name} cannot launch clusters of {p.cluster} blocks "
                             f"of {p.block_dim} threads; ask for at most {MAX_CLUSTER}")
        self.plan = block_plan(self.s.n, self.s.R, d.sm_count, d.arch, nonportable=False,
                               graph_block=p.graph_block, launch_steps=p.launch_steps)

    def _launch(self, steps: int) -> None:
        """One launch: ``steps`` steps of every replica (pending requests spread to the replicas
        before, their flags folded back into the request after)."""
        s = self.s
        k, dev = s.k, s.device
        if not self._checked:
            self._check_cluster()
        if self._rflag is None:
            self._rflag = wp.zeros(s.R, dtype=int, device=dev)
        bd, c = self.block_dim, self.cluster
        wp.launch(k.spread_rebuild, dim=s.R, inputs=[s.rebuild, self._rflag], device=dev)
        wp.launch(k.clear_rebuild, dim=1, inputs=[s.rebuild], device=dev)
        launch = {} if dev == "cpu" else {"block_dim": bd}
        wp.launch(self._kernel(), dim=s.R * bd * c, inputs=s.block_args(steps, self._rflag, bd * c), device=dev,
                  **launch)
        wp.launch(k.gather_rebuild, dim=s.R, inputs=[self._rflag, s.rebuild], device=dev)

    def advance(self, steps: int, chunk: int | None = None) -> None:
        """Chunks of at most ``chunk`` steps (default ``plan.launch_steps``), one launch each; the
        status is read after each.  A chunk that went bad is run again a step at a time from its
        saved start, so the error is reported at its exact step, with that step's state left.  A
        chunk whose rebuild overflowed a row or a cell is redone from its saved start with grown
        arrays."""
        s = self.s
        B = chunk or self.plan.launch_steps
        one_at_a_time = lambda k: self.advance(k, chunk=1)  # noqa: E731
        while steps > 0:
            n = min(steps, B)
            live = self.chunks.save_start()
            self._launch(n)
            status = s.status.numpy()
            overflow = bool(status[ST_OVERFLOW] or status[ST_CELL_OVERFLOW])
            if status[ST_ERROR] and not overflow:
                if n > 1:
                    self.chunks.locate_error(live, status, n, one_at_a_time)
                s.parity ^= 1  # the one step that went bad: its state is left, as the host loop's
                s.step += 1
                raise self.chunks.error(int(status[ST_ERROR]), s.step, s.step)
            if overflow:
                self.chunks.grow_or_locate(live, status, n, one_at_a_time)
                self.chunks.redo(live, status)
                continue
            s.parity ^= n % 2
            s.step += n
            steps -= n
