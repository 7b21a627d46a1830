"""The host loop: one recorded launch of the step kernel a step, the status read after each (the
CPU's path; on CUDA the steps that do not fill a graph block, and the replay of a chunk that went
bad)."""

from __future__ import annotations

import warp as wp

from ..device_state import DeviceState
from ..kernels import ST_ERROR
from .chunks import Chunks

__all__ = ["HostLoop", "StepCommands"]


class StepCommands:
    """The step kernel's recorded launches, one for each parity, by rebuild-test period (cached
    until the list's capacities change)."""

    def __init__(self, state: DeviceState):
        self.s = state
        self._cache: dict = {}

    def clear(self) -> None:
        self._cache.clear()

    def _record(self, parity: int, check_every: int, max_move: float | None):
        s = self.s
        nl = s.nlist
        if check_every == 1:
            trigger, max_move = 0.5 * nl.skin, 1e30
        else:
            trigger = 0.5 * nl.skin - (check_every - 1) * max_move
            if trigger <= 0.0:
                raise ValueError(f"skin {nl.skin:g} leaves no room for {check_every - 1} unchecked steps")
        inputs = s.step_args(parity, trigger, max_move)
        if s.serial_step:  # CPU: one thread runs the particles in tag order, each pair evaluated once
            kernel = s.k.step_serial_by_tag if s.by_tag else s.k.step_serial
            return wp.launch(kernel, dim=1, inputs=inputs + [nl.first, s.slot], device=s.device, record_cmd=True)
        return wp.launch(s.k.step, dim=s.N, inputs=inputs, device=s.device, record_cmd=True)

    def __call__(self, check_every: int = 1, max_move: float | None = None):
        """The two launches (parity 0 and 1) with a rebuild test every ``check_every`` steps; above 1
        the unchecked steps may each move ``max_move`` (the rebuild trigger shrinks by their sum)."""
        nl = self.s.nlist
        key = (check_every, nl.capacity, nl.cell_capacity if nl.builder == "cells" else 0, self.s.by_tag)
        if key not in self._cache:
            self._cache[key] = [self._record(0, check_every, max_move), self._record(1, check_every, max_move)]
        return self._cache[key]


class HostLoop:
    """Steps one launch at a time from the host, rebuilding the list where the last step asked."""

    path = "host"
    unsafe_blocks = 0

    def __init__(self, state: DeviceState, chunks: Chunks, commands: StepCommands):
        self.s = state
        self.chunks = chunks
        self.commands = commands

    def invalidate(self) -> None:
        self.commands.clear()

    def advance(self, steps: int) -> None:
        s = self.s
        cmds = self.commands()
        rebuild = s.rebuild.numpy()
        status = s.status.numpy()
        for _ in range(steps):
            if rebuild[0]:
                self.chunks.grow(None, s.step, s.step, lambda: s.nlist.build(s.x[s.parity], s.rebuild, s.status))
                cmds = self.commands()  # capacity may have grown
            cmds[s.parity].launch()
            s.parity ^= 1
            s.step += 1
            if s.device != "cpu":
                rebuild = s.rebuild.numpy()
                status = s.status.numpy()
            if status[ST_ERROR]:
                raise self.chunks.error(int(status[ST_ERROR]), s.step, s.step)
