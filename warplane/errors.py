"""What a run that goes bad raises, and the limits that decide it.

* :class:`SimulationError`: non-finite values, a particle moving farther than :data:`MAX_STEP`
  sigma in one step (the integration blew up), a neighbour list that cannot grow; it names the
  exact step.
* :class:`ProtocolInterrupted`: ``should_stop()`` turned true during the initial protocol.

No Warp here: sweeps and the CLI import these without starting a device.
"""

from __future__ import annotations

__all__ = ["MAX_STEP", "ERR_NONFINITE", "ProtocolInterrupted", "SimulationError", "bad_step_error", "when"]

#: A particle that moves farther than MAX_STEP * sigma in one step stops the run (blow-up).
MAX_STEP = 0.25
#: The error bit the kernels raise for a non-finite position or velocity (``kernels.ERR_NONFINITE``).
ERR_NONFINITE = 1


class SimulationError(RuntimeError):
    """A run went bad (NaN, a particle moving too fast for the neighbour list ...).

    Raised by ``run`` (and the initial protocol) of :class:`~warplane.Simulation` and
    :class:`~warplane.Ensemble`; the state is left as it was at the step of detection.  Picklable,
    so that sweeps running points in worker processes can pass it back.

    Parameters
    ----------
    message : str
        What went wrong, with a hint (e.g. reduce dt); ``str(err)``.
    step : int
        The step that went bad; kept as the attribute ``step``.  On CUDA a chunk of steps (a graph
        block or a replica-block launch) that went bad is run again a step at a time from its start
        (the same trajectory), so this is the exact step there too, and the state left is that step's.
    """

    def __init__(self, message: str, step: int):
        super().__init__(message)
        self.step = step

    def __reduce__(self):  # picklable (sweeps run CPU points in worker processes)
        return (type(self), (str(self), self.step))


class ProtocolInterrupted(RuntimeError):
    """``should_stop()`` turned true during the initial protocol of a :class:`Simulation`.

    ``step`` is the protocol step reached, ``steps`` the protocol's length (``init_steps``).
    """

    def __init__(self, step: int, steps: int):
        super().__init__(f"the initial protocol was stopped at step {step} of {steps}")
        self.step, self.steps = step, steps

    def __reduce__(self):
        return (type(self), (self.step, self.steps))


def when(first: int, last: int) -> str:
    """'at step N', or 'between steps A and B' for a chunk whose exact step is not known."""
    return f"at step {last}" if first == last else f"between steps {first} and {last}"


def bad_step_error(bits: int, first: int, last: int, dt: float) -> SimulationError:
    """The error of a run whose kernels raised the error ``bits`` between steps ``first`` and ``last``."""
    if bits & ERR_NONFINITE:
        why = "a position or velocity became NaN/inf"
    else:
        why = f"a particle moved more than {MAX_STEP} sigma in one step (the integration blew up)"
    return SimulationError(f"simulation went bad {when(first, last)} (t = {last * dt:g}): {why}. Hint: reduce dt "
                           f"(now {dt:g}) or check the initial state and parameters.", last)
