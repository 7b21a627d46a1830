"""Triggers: when an operation attached to a run fires.

An operation is any callable ``operation(sim)`` attached with ``sim.attach(operation, trigger)``
(the same on an :class:`~warplane.Ensemble`, which passes itself).  The one run loop
(:meth:`warplane.engine.Engine.run`) advances the system straight to the next step at which some
trigger fires (one call into the stepping code, no per-step Python work), fires the operations due
there in the order they were attached, and goes on.

Semantics (the same for every trigger):

* A trigger fires at absolute step counts (steps since the end of the initial protocol), not at
  counts relative to the start of a ``run()`` call: ``Periodic(100)`` fires at steps 100, 200, ...
  however the run is cut into ``run()`` calls.
* ``run()`` fires only at steps it reaches by stepping: never at the step it starts from (a run
  started at step 0 does not fire at step 0; record the initial state yourself if you want it).
* Several operations due at the same step fire in attach order.
* An operation attached while a run is going on (by another operation) fires first at its next
  event after the current step; a detached one never fires again, also not later at the same step.
* ``run(steps, until=f)`` polls ``f()`` after each event's operations (not after the last step):
  True ends the run at that step (a stop flag, a time limit).
* An operation that raises stops the run at the step it fired at (the system stays there, the rest
  of that step's operations do not fire) and the exception propagates with a note naming the step.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["Trigger", "Periodic", "EveryTime"]


class Trigger:
    """Base class: ``bind(dt)`` gives the trigger in steps, ``next_after(step)`` its next firing step."""

    def bind(self, dt: float) -> "Trigger":
        """The trigger for a run with time step ``dt``.

        Parameters
        ----------
        dt : float
            The run's time step (units of sqrt(m sigma^2 / epsilon)).

        Returns
        -------
        Trigger
            A trigger counting steps (step-based triggers return themselves).
        """
        return self

    def next_after(self, step: int) -> int:
        """The smallest step > ``step`` at which the trigger fires.

        Parameters
        ----------
        step : int
            The current step count (steps since the end of the initial protocol).

        Returns
        -------
        int
        """
        raise NotImplementedError


class Periodic(Trigger):
    """Fire every ``every_steps`` steps: at the steps that are multiples of ``every_steps``.

    Parameters
    ----------
    every_steps : int
        The period in steps (>= 1), else ``ValueError`` naming it.
    """

    def __init__(self, every_steps: int):
        if isinstance(every_steps, bool) or not isinstance(every_steps, numbers.Integral) or every_steps < 1:
            raise ValueError(f"every_steps must be a positive integer, got {every_steps!r}")
        self.every_steps = int(every_steps)

    def bind(self, dt: float) -> "Periodic":
        """The trigger itself (it counts steps whatever the time step).

        Parameters
        ----------
        dt : float
            The run's time step (not used).

        Returns
        -------
        Periodic
        """
        return self

    def next_after(self, step: int) -> int:
        """The next multiple of ``every_steps`` after ``step``.

        Parameters
        ----------
        step : int
            The current step count.

        Returns
        -------
        int
        """
        k = self.every_steps
        return (step // k + 1) * k

    def __repr__(self) -> str:
        return f"Periodic({self.every_steps})"

    def __eq__(self, other) -> bool:
        return isinstance(other, Periodic) and other.every_steps == self.every_steps

    def __hash__(self) -> int:
        return hash(("Periodic", self.every_steps))


class EveryTime(Trigger):
    """Fire every ``interval`` of simulated time.  Bound to a run it becomes
    ``Periodic(interval / dt)``; an interval that is not a whole number of time steps is refused.

    Parameters
    ----------
    interval : float
        Simulated time between two firings (> 0, units of sqrt(m sigma^2 / epsilon)), else
        ``ValueError`` naming it.
    """

    def __init__(self, interval: float):
        if (isinstance(interval, bool) or not isinstance(interval, numbers.Real) or not math.isfinite(interval)
                or interval <= 0):
            raise ValueError(f"interval must be a positive number (simulated time), got {interval!r}")
        self.interval = float(interval)

    def bind(self, dt: float) -> Periodic:
        """``Periodic(interval / dt)``.

        Parameters
        ----------
        dt : float
            The run's time step; ``interval / dt`` must be a whole number (to 1e-9), else
            ``ValueError`` naming ``interval``.

        Returns
        -------
        Periodic
        """
        n = self.interval / dt
        k = round(n)
        if k < 1 or abs(n - k) > 1e-9 * max(1.0, n):
            raise ValueError(f"EveryTime interval = {self.interval!r} is not a whole number of time steps "
                             f"(dt = {dt!r}, interval / dt = {n:.9g}); choose a multiple of dt")
        return Periodic(int(k))

    def next_after(self, step: int) -> int:
        """Not defined before :meth:`bind` (raises ``ValueError``).

        Parameters
        ----------
        step : int
            The current step count.

        Returns
        -------
        int
        """
        raise ValueError("EveryTime must be bound to a run's dt first (trigger.bind(dt))")

    def __repr__(self) -> str:
        return f"EveryTime({self.interval!r})"
