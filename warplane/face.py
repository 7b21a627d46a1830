"""What the two faces of the engine share: :class:`Face`, the base of :class:`warplane.Simulation`
(one system, scalar read-outs) and :class:`warplane.Ensemble` (R systems, array read-outs) -- a
view of one :class:`warplane.engine.Engine` with its run loop, bookkeeping and exact state -- and
:func:`one_replica`, which turns what a writer of one system was given into (engine, replica).

The faces stand above the engine: this module imports it, and the engine knows no face.
"""

from __future__ import annotations

from typing import Callable

from .engine import Engine
from .triggers import Trigger

__all__ = ["Face", "one_replica"]


class Face:
    """What :class:`~warplane.Simulation` and :class:`~warplane.Ensemble` share: a view of one
    :class:`Engine` (``self.engine``), its run loop, bookkeeping and exact state.  The read-outs
    (scalars for a Simulation, arrays for an Ensemble) are the faces' own, computed by the engine."""

    _engine: Engine
    #: True for a face of one system (Simulation), False for R systems (Ensemble)
    _one_system: bool = False

    @classmethod
    def _wrap(cls, engine: Engine):
        self = cls.__new__(cls)
        self._engine = engine
        return self

    @property
    def engine(self) -> Engine:
        """The replica-batch engine behind this face."""
        return self._engine

    # ---- the run loop
    def run(self, steps: int, until: Callable[[], bool] | None = None):
        """Advance ``steps`` velocity-Verlet steps of the equations of motion, eq. (cov).

        Attached operations (:meth:`attach`) fire on their triggers (semantics:
        :mod:`warplane.triggers`), called with this object.  A run that goes bad (non-finite
        values, a particle moving more than ``MAX_STEP`` sigma in one step) raises
        :class:`~warplane.SimulationError`.

        Parameters
        ----------
        steps : int
            Number of time steps dt to advance; a non-negative integer (0 does nothing), else
            ``ValueError``.  The time advances by ``steps * dt`` (units sqrt(m sigma^2/epsilon)).
        until : callable, optional
            ``until() -> bool``, polled after each event's operations before the end of the run;
            True ends the run there (at that step).  Default None: run all ``steps``.

        Returns
        -------
        Simulation or Ensemble
            ``self``, for chaining (``sim.run(1000).thermo()``).
        """
        self._engine.run(steps, self, until)
        return self

    def attach(self, operation: Callable, trigger: Trigger | None = None, every: int | None = None) -> Callable:
        """Call ``operation(self)`` on ``trigger`` during :meth:`run`.

        Exactly one of ``trigger`` and ``every`` is given (``attach(op, k)`` with an integer k is
        read as ``every=k``).  Operations fire in the order attached; an exception raised by one
        stops the run at that step (with a note naming the operation).

        Parameters
        ----------
        operation : callable
            ``operation(subject)``, called with this Simulation / Ensemble; must be callable,
            else ``ValueError``.
        trigger : warplane.triggers.Trigger or int, optional
            When to fire, e.g. ``Periodic(k)`` or ``EveryTime(dt)`` (see :mod:`warplane.triggers`);
            an integer k means ``Periodic(k)``.  Default None (then ``every`` is needed).
        every : int, optional
            Fire every ``every`` steps (at the steps that are multiples of it; never at the step a
            run starts from); a positive integer, else ``ValueError``.  Default None.

        Returns
        -------
        callable
            ``operation`` itself, to pass to :meth:`detach` later.
        """
        return self._engine.attach(operation, trigger, every)

    def detach(self, operation: Callable) -> None:
        """Stop firing ``operation`` (every attachment of it), at once.

        Also not later in the current step's events if a run is going on.  An operation that is
        not attached is ignored.

        Parameters
        ----------
        operation : callable
            What :meth:`attach` was given (compared by equality, so pass the same bound method).
        """
        self._engine.detach(operation)

    # ---- bookkeeping
    @property
    def device(self) -> str:
        """The Warp device the state lives on, as Warp names it ("cpu", "cuda:0", ...)."""
        return self._engine.device

    @property
    def precision(self) -> str:
        """The floating-point precision of the device arrays: "float64" or "float32"."""
        return self._engine.precision

    @property
    def N(self) -> int:
        """Particles per system."""
        return self._engine.n

    @property
    def step(self) -> int:
        """Steps run since the initial protocol ended (or the step of the snapshot / state started from)."""
        return self._engine.step

    @property
    def time(self) -> float:
        """Simulated time ``step * dt``, in units sqrt(m sigma^2/epsilon)."""
        return self._engine.time

    @property
    def skin(self) -> float:
        """Verlet-list skin in sigma (list radius = cut-off + skin)."""
        return self._engine.skin

    @property
    def sort_every(self) -> int:
        """Steps between spatial sorts of the particles, 0 = never (see :mod:`warplane.sorting`)."""
        return self._engine.sort_every

    @property
    def neighbor_list_builds(self) -> int:
        """Number of Verlet-list builds so far: the host-triggered ones (the rebuilds inside a CUDA graph
        block or a replica block, warplane.steppers, are not counted)."""
        return self._engine.neighbor_list_builds

    @property
    def unsafe_blocks(self) -> int:
        """CUDA graph blocks redone with a rebuild test every step (a step longer than the unchecked
        steps allow: ``warplane.steppers.graphs``, max(MAX_MOVE sigma, MOVE_PER_V0 V0 dt))."""
        return self._engine.unsafe_blocks

    # ---- exact state
    def state_dict(self) -> dict:
        """Everything needed to continue bit for bit (see :meth:`Engine.state_dict`)."""
        return self._engine.state_dict()

    @classmethod
    def from_state_dict(cls, state: dict, device: str = "cpu"):
        """Rebuild from :meth:`state_dict` (exact continuation on the same device).

        Parameters
        ----------
        state : dict
            A dict returned by ``state_dict()`` (format ``STATE_FORMAT``, "warplane-state-1"), e.g.
            from :func:`warplane.io.load_checkpoint`; another format raises ``ValueError``.  A
            :class:`~warplane.Simulation` needs a state of one replica.
        device : str, optional
            Warp device to restore onto, "cpu" (default) or "cuda", "cuda:0", ...; bit-for-bit
            continuation holds on the device (and precision) the state was saved from.

        Returns
        -------
        Simulation or Ensemble
            The restored object, at the saved step, with no operations attached.
        """
        return cls._wrap(cls._check_engine(Engine.from_state_dict(state, device=device)))

    @classmethod
    def _check_engine(cls, engine: Engine) -> Engine:
        return engine


def one_replica(source, replica, who: str) -> tuple[Engine, int]:
    """``(engine, replica index)`` of what a writer of one system was given: a
    :class:`~warplane.Simulation` (replica None or 0), or an :class:`~warplane.Ensemble` with an
    explicit ``replica``.  An Ensemble without one is refused (a ValueError naming ``replica``)."""
    if isinstance(source, Face) and source._one_system:
        if replica not in (None, 0):
            raise ValueError(f"{who}: replica = {replica!r} given with a Simulation (one system: replica 0)")
        return source.engine, 0
    if isinstance(source, Face):
        if replica is None:
            raise ValueError(f"{who} was given an Ensemble of {source.R} replicas without a replica: pass "
                             f"replica=<index in [0, {source.R - 1}]> to choose the system it writes")
        return source.engine, source.engine.check_replica(replica)
    raise ValueError(f"{who} needs a warplane.Simulation or Ensemble, got {type(source).__name__}")
