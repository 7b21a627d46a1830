"""The engine's steppers: one interface, ``advance(steps)``, three ways to run the steps.

* :class:`~warplane.steppers.host.HostLoop`: a recorded launch a step (the CPU);
* :class:`~warplane.steppers.graphs.CapturedGraphs`: CUDA graphs of ``graph_block`` steps;
* :class:`~warplane.steppers.blocks.ReplicaBlocks`: a thread block or cluster a replica, many steps a
  launch.

Each works on a :class:`warplane.device_state.DeviceState` and shares
:class:`~warplane.steppers.chunks.Chunks` (save a chunk's start, redo it, locate the exact step that
went bad, grow the list).
:func:`make_stepper` builds the one a :class:`warplane.plan.Plan` names.  A stepper also has
``invalidate()`` (drop what it captured or recorded, after a restore or a parameter change) and
``unsafe_blocks`` (graph blocks redone with a test every step; 0 elsewhere).
"""

from __future__ import annotations

from ..device_state import DeviceState
from ..plan import Plan
from .blocks import ReplicaBlocks
from .chunks import Chunks
from .graphs import CapturedGraphs
from .host import HostLoop, StepCommands

__all__ = ["make_stepper"]


def make_stepper(plan: Plan, state: DeviceState, explicit: bool = False):
    """The stepper of ``plan`` over ``state`` (``explicit``: a plan the user gave, held to exactly)."""
    chunks = Chunks(state)
    if plan.path == "blocks":
        return ReplicaBlocks(state, chunks, plan, explicit)
    commands = StepCommands(state)
    host = HostLoop(state, chunks, commands)
    return CapturedGraphs(state, chunks, commands, host, plan.graph_block) if plan.path == "graph" else host
