"""The CUDA path of the engine's step loop: blocks of ``graph_block`` steps captured as one CUDA
graph, with the rebuild test of the neighbour list inside the graph every ``CHECK_EVERY`` steps.

:class:`GraphBlocks` is a part of :class:`warplane.engine.Engine` (one of its bases); it holds no
state of its own and works on the engine's arrays.  The CPU path and the recorded step launches
(``_cmds``) that both paths replay live in :mod:`warplane.engine`.
"""

from __future__ import annotations

import warp as wp

from .kernels import ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, ST_UNSAFE

__all__ = ["GraphBlocks", "CHECK_EVERY", "MAX_MOVE"]

#: On CUDA the rebuild request is checked every CHECK_EVERY steps inside the captured graph (a
#: conditional node costs ~5 us, as much as the step itself at N = 6400); the list then has to stay
#: valid for CHECK_EVERY - 1 unchecked steps of at most MAX_MOVE * sigma each.
CHECK_EVERY = 4
MAX_MOVE = 0.02


class GraphBlocks:
    """The CUDA graph blocks of :class:`warplane.engine.Engine` (``_advance_cuda`` and its graphs)."""

    def _graph_check_every(self) -> int:
        """CHECK_EVERY if the skin leaves room for the unchecked steps' margin, else 1 (test every step)."""
        margin = (CHECK_EVERY - 1) * MAX_MOVE * self._params[0].sigma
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
        step by step with the host-driven loop (a rebuild test every step) if a particle moved more
        than MAX_MOVE in one step, which the unchecked steps do not allow."""
        B = self._graph_block
        while steps >= B:
            live = self._save_chunk_start()
            wp.capture_launch(self._graph(self._graph_check_every()))
            status = self._status.numpy()
            overflow = bool(status[ST_OVERFLOW] or status[ST_CELL_OVERFLOW])
            # after an overflow the block ran on truncated lists: a blow-up there is an artefact of
            # the missing pairs (it follows within ~50 steps), so the block is redone, not reported
            if status[ST_ERROR] and not overflow:
                self._raise_error(int(status[ST_ERROR]), self._step, self._step + B)
            unsafe = bool(status[ST_UNSAFE])
            if overflow:
                self._nlist.grow(status)
            if overflow or unsafe:
                self._redo_chunk(live, status)
                if unsafe:
                    self.unsafe_blocks += 1
                    self._advance_host(B)  # advances self._step
                    steps -= B
                continue
            self._step += B
            steps -= B
        self._advance_host(steps)
