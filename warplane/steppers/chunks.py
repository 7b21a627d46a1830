"""What every stepper does around a chunk of steps: save its start, redo it, find the exact step that
went bad, grow the neighbour list after an overflow.

A CUDA stepper advances many steps without looking (a captured graph block, a replica-block launch),
then reads the status once.  A chunk that overflowed a row or a cell is redone from its saved start
with grown arrays; a chunk that went bad is run again a step at a time from its start (the same
kernels, so the same trajectory bit for bit: it depends on neither the chunking nor the rebuild
schedule), which stops at the exact step that goes bad and leaves that step's state, as the CPU's
host loop does.
"""

from __future__ import annotations

from typing import Callable

import warp as wp

from ..device_state import DeviceState
from ..errors import SimulationError, bad_step_error, when
from ..kernels import ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, ST_UNSAFE

__all__ = ["Chunks"]


class Chunks:
    """Save / redo / locate / grow for the chunks of one :class:`DeviceState`."""

    def __init__(self, state: DeviceState):
        self.s = state
        self._backup = None

    def save_start(self) -> tuple:
        """Copy the live state (x_n at the current parity, v_{n-1/2}, images) into the backup before a
        chunk that may have to be redone; returns the live arrays for :meth:`redo`."""
        s = self.s
        if self._backup is None:
            self._backup = [wp.empty_like(a) for a in (s.x[0], s.vh, s.image)]
        live = (s.x[s.parity], s.vh, s.image)
        for dst, src in zip(self._backup, live):
            wp.copy(dst, src)
        return live

    def redo(self, live: tuple, status) -> None:
        """Back to the chunk's saved start: clear the overflow, unsafe and error flags of ``status``
        (the host copy) on the device, restore ``live`` from the backup, request a rebuild."""
        status[ST_OVERFLOW] = status[ST_CELL_OVERFLOW] = status[ST_UNSAFE] = status[ST_ERROR] = 0
        self.s.status.assign(status)
        for dst, src in zip(live, self._backup):
            wp.copy(dst, src)
        self.s.rebuild.fill_(1)

    def locate_error(self, live: tuple, status, n: int, replay: Callable[[int], None]) -> None:
        """A chunk of ``n`` steps from the current step went bad (``status``: its host copy): back to
        its start and through it again one step at a time with ``replay(n)``, which raises at the
        exact step; an error that does not recur is reported with the chunk's step range."""
        first, bits = self.s.step, int(status[ST_ERROR])
        self.redo(live, status)
        replay(n)
        raise self.error(bits, first, first + n)

    def grow_or_locate(self, live: tuple, status, n: int, replay: Callable[[int], None]) -> None:
        """Grow the arrays after an overflow in a chunk of ``n`` steps from the current step.  If the
        growth is refused (an array past the 2^31-byte limit), the chunk is run again a step at a time
        from its saved start, so that the error names the build that overflowed, at its exact step."""
        try:
            self.grow(status, self.s.step, self.s.step + n if n > 1 else self.s.step)
        except SimulationError:
            if n == 1:
                raise
            self.redo(live, status)
            replay(n)
            raise

    def grow(self, status, first: int, last: int, build: Callable[[], None] | None = None) -> None:
        """Grow the list and cell arrays after an overflow between steps ``first`` and ``last`` (or, with
        ``build``, call it: a host-side build that grows them itself); an array that would pass the
        2^31-byte limit stops the run with a SimulationError that says when."""
        try:
            self.s.nlist.grow(status) if build is None else build()
        except RuntimeError as err:
            raise SimulationError(f"simulation went bad {when(first, last)} (t = {last * self.s.params[0].dt:g}): "
                                  f"{err}", last) from err

    def error(self, bits: int, first: int, last: int) -> SimulationError:
        return bad_step_error(bits, first, last, self.s.params[0].dt)
