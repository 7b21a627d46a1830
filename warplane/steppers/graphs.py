"""Captured CUDA graphs: blocks of ``graph_block`` steps replayed as one graph, the rebuild test of
the neighbour list inside the graph every ``CHECK_EVERY`` steps (a conditional node: no host
synchronisation); the steps that do not fill a block run on the host loop."""

from __future__ import annotations

import warp as wp

from ..device_state import DeviceState
from ..kernels import ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, ST_UNSAFE
from .chunks import Chunks
from .host import HostLoop, StepCommands

__all__ = ["CHECK_EVERY", "CapturedGraphs", "MAX_MOVE", "MOVE_PER_V0", "UNSAFE_HOLD"]

#: The rebuild request is tested every CHECK_EVERY steps inside a graph (a conditional node costs
#: about as much as a step of a small system); the list then has to stay valid for CHECK_EVERY - 1
#: unchecked steps of at most ``max_move`` each (:meth:`CapturedGraphs.max_move`).
CHECK_EVERY = 4
#: The unchecked steps' move bound: MAX_MOVE sigma, or MOVE_PER_V0 V0 dt for a faster drive (the
#: fastest particles of a driven run move at up to ~1.5 V0).
MAX_MOVE = 0.02
MOVE_PER_V0 = 1.5
#: After a block flagged unsafe, this many blocks run as graphs with a test every step before blocks
#: with CHECK_EVERY are tried again (a run whose every block is unsafe then redoes one block in 11).
UNSAFE_HOLD = 10


class CapturedGraphs:
    """The graph path of a :class:`DeviceState` (blocks of ``graph_block`` steps)."""

    path = "graph"

    def __init__(self, state: DeviceState, chunks: Chunks, commands: StepCommands, host: HostLoop, graph_block: int):
        self.s = state
        self.chunks = chunks
        self.commands = commands
        self.host = host
        self.graph_block = int(graph_block)
        self.unsafe_blocks = 0  # blocks redone with a test every step (a step > max_move)
        self._unsafe_hold = 0   # blocks left to run with a test every step after an unsafe one
        self._graphs: dict = {}

    def invalidate(self) -> None:
        self._graphs.clear()
        self.commands.clear()

    def max_move(self) -> float:
        """The longest step the unchecked steps of a block allow without a redo: MAX_MOVE sigma, or
        MOVE_PER_V0 V0 dt at the largest V0 when that is longer.  A longer step is flagged
        (status[ST_UNSAFE]) and the block redone with a test every step, so the bound decides the
        speed, never the trajectory."""
        p0 = self.s.params[0]
        fast = MOVE_PER_V0 * max(abs(p.V0) for p in self.s.params) * p0.dt
        return max(MAX_MOVE * p0.sigma, fast)

    def check_every(self) -> int:
        """CHECK_EVERY if the skin leaves room for the unchecked steps' margin and no block was
        flagged unsafe in the last UNSAFE_HOLD blocks, else 1 (test every step)."""
        if self._unsafe_hold > 0:
            return 1
        margin = (CHECK_EVERY - 1) * self.max_move()
        return CHECK_EVERY if 0.5 * self.s.nlist.skin > margin else 1

    def graph(self, check_every: int):
        """A captured graph of graph_block steps; every ``check_every`` steps a conditional node
        rebuilds the list if the step kernel requested it."""
        s = self.s
        nl = s.nlist
        key = (check_every, nl.capacity, getattr(nl, "cell_capacity", 0), s.parity, s.by_tag)
        if key not in self._graphs:
            cmds = self.commands(check_every, self.max_move())
            with wp.ScopedCapture(device=s.device) as cap:
                for k in range(self.graph_block):
                    par = (s.parity + k) % 2
                    if k % check_every == 0:
                        wp.capture_if(s.rebuild, on_true=lambda par=par: nl.launch_build(s.x[par], s.rebuild, s.status))
                    cmds[par].launch()
            self._graphs[key] = cap.graph
        return self._graphs[key]

    def advance(self, steps: int) -> None:
        """Whole blocks as graphs; a block is redone from its saved start if a list or cell overflowed
        (after growing it), or tested every step if a particle moved more than ``max_move`` in one
        step; the UNSAFE_HOLD blocks after it keep the test every step.  The rest on the host loop."""
        s = self.s
        B = self.graph_block
        while steps >= B:
            live = self.chunks.save_start()
            check_every = self.check_every()
            wp.capture_launch(self.graph(check_every))
            status = s.status.numpy()
            overflow = bool(status[ST_OVERFLOW] or status[ST_CELL_OVERFLOW])
            unsafe = bool(status[ST_UNSAFE])
            # after an overflow the block ran on truncated lists, and after an unsafe step on a list
            # that may have been stale: an error there may be an artefact of the missing pairs, so the
            # block is redone (tested every step after an unsafe one), and an error that recurs is
            # reported from the redo
            if status[ST_ERROR] and not (overflow or unsafe):
                self.chunks.locate_error(live, status, B, self.host.advance)  # raises at the exact step
            if overflow:
                self.chunks.grow_or_locate(live, status, B, self.host.advance)
            if overflow or unsafe:
                self.chunks.redo(live, status)
                if unsafe:  # only a block with unchecked steps can be (max_move is infinite at k = 1)
                    self.unsafe_blocks += 1
                    self._unsafe_hold = UNSAFE_HOLD + 1  # the redo is the first of the held blocks
                continue
            if check_every == 1 and self._unsafe_hold > 0:
                self._unsafe_hold -= 1
            s.step += B
            steps -= B
        self.host.advance(steps)
