"""The CUDA path of the engine's step loop: blocks of ``graph_block`` steps captured as one CUDA
graph, with the rebuild test of the neighbour list inside the graph every ``CHECK_EVERY`` steps.

:class:`GraphBlocks` is a part of :class:`warplane.engine.Engine` (one of its bases); it holds no
state of its own and works on the engine's arrays.  The CPU path and the recorded step launches
(``_cmds``) that both paths replay live in :mod:`warplane.engine`.
"""

from __future__ import annotations

import warp as wp

from .kernels import ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, ST_UNSAFE

__all__ = ["GraphBlocks", "CHECK_EVERY", "MAX_MOVE", "MOVE_PER_V0", "UNSAFE_HOLD"]

#: On CUDA the rebuild request is checked every CHECK_EVERY steps inside the captured graph (a
#: conditional node costs ~5 us, as much as the step itself at N = 6400); the list then has to stay
#: valid for CHECK_EVERY - 1 unchecked steps of at most ``max_move`` each (:meth:`GraphBlocks._max_move`:
#: MAX_MOVE * sigma, or MOVE_PER_V0 * V0 * dt for a faster drive).
CHECK_EVERY = 4
MAX_MOVE = 0.02
#: The fastest particles of a driven run move at up to ~1.5 V0 (L = 80, a_y/a_x = 1, frames every
#: t = 10 over 4000 <= t <= 10^4: the fastest |v| of a frame is 20.8-29.4, median 24.5, at V0 = 20 and
#: 18.0-22.9, median 19.4, at V0 = 15), so a bound of 0.02 sigma a step flagged every block at V0 = 20
#: and many at V0 = 15; the bound grows with V0.
MOVE_PER_V0 = 1.5
#: After a block flagged unsafe, this many blocks run as graphs with a test every step before blocks
#: with CHECK_EVERY are tried again (a run whose every block is unsafe then redoes one block in 11).
UNSAFE_HOLD = 10


class GraphBlocks:
    """The CUDA graph blocks of :class:`warplane.engine.Engine` (``_advance_cuda`` and its graphs)."""

    def _max_move(self) -> float:
        """The longest step the unchecked steps of a graph block allow without a redo: MAX_MOVE sigma,
        or MOVE_PER_V0 * V0 * dt at the ensemble's largest V0 when that is longer.  A longer step
        is flagged (status[ST_UNSAFE]) and the block redone with a test every step, so the bound
        decides the speed, never the trajectory."""
        p0 = self._params[0]
        fast = MOVE_PER_V0 * max(abs(p.V0) for p in self._params) * p0.dt
        return max(MAX_MOVE * p0.sigma, fast)

    def _graph_check_every(self) -> int:
        """CHECK_EVERY if the skin leaves room for the unchecked steps' margin and no block was
        flagged unsafe in the last UNSAFE_HOLD blocks, else 1 (test every step)."""
        if self._unsafe_hold > 0:
            return 1
        margin = (CHECK_EVERY - 1) * self._max_move()
        return CHECK_EVERY if 0.5 * self._nlist.skin > margin else 1

    def _graph(self, check_every: int):
        """A captured CUDA graph of graph_block steps; every ``check_every`` steps a conditional
        node rebuilds the list if the step kernel requested it (no host synchronisation)."""
        key = ("graph", check_every, self._nlist.capacity, getattr(self._nlist, "cell_capacity", 0), self._parity)
        if key not in self._graphs:
            cmds = self._cmds(check_every)
            nl = self._nlist
            with wp.ScopedCapture(device=self._device) as cap:
                for s in range(self._graph_block):
                    par = (self._parity + s) % 2
                    if s % check_every == 0:
                        wp.capture_if(self._rebuild, on_true=lambda par=par: nl.launch_build(
                            self._x[par], self._rebuild, self._status))
                    cmds[par].launch()
            self._graphs[key] = cap.graph
        return self._graphs[key]

    def _advance_cuda(self, steps: int) -> None:
        """Blocks of graph_block steps as one captured graph (rebuild test every CHECK_EVERY steps);
        a block is redone from its saved start if a list or cell overflowed (after growing it), or
        as a graph with a rebuild test every step if a particle moved more than ``max_move`` in one
        step, which the unchecked steps do not allow; the UNSAFE_HOLD blocks after it keep the test
        every step.  (Until 2026-12-17 an unsafe block was redone with the host-driven loop, a host
        synchronisation a step, and with a bound of 0.02 sigma every block at V0 = 20 was flagged.)"""
        B = self._graph_block
        while steps >= B:
            live = self._save_chunk_start()
            check_every = self._graph_check_every()
            wp.capture_launch(self._graph(check_every))
            status = self._status.numpy()
            overflow = bool(status[ST_OVERFLOW] or status[ST_CELL_OVERFLOW])
            unsafe = bool(status[ST_UNSAFE])
            # after an overflow the block ran on truncated lists, and after an unsafe step on a list
            # that may have been stale: an error there may be an artefact of the missing pairs (a
            # blow-up follows an overflow within ~50 steps), so the block is redone (tested every
            # step after an unsafe one), and an error that recurs is reported from the redo
            if status[ST_ERROR] and not (overflow or unsafe):
                self._locate_error(live, status, B, self._advance_host)  # raises at the exact step
            if overflow:
                self._grow_or_locate(live, status, B, self._advance_host)
            if overflow or unsafe:
                self._redo_chunk(live, status)
                if unsafe:  # only a block with unchecked steps can be (max_move is infinite at k = 1)
                    self.unsafe_blocks += 1
                    self._unsafe_hold = UNSAFE_HOLD + 1  # the redo is the first of the held blocks
                continue
            if check_every == 1 and self._unsafe_hold > 0:
                self._unsafe_hold -= 1
            self._step += B
            steps -= B
        self._advance_host(steps)
