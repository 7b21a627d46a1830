"""The simulation: one system of the paper's model, a thin face over the replica-batch engine.

A :class:`Simulation` is an :class:`warplane.engine.Engine` of R = 1 replica with scalar
read-outs (``thermo()`` a dict of floats, ``order_parameter()`` a float, ``snapshot()`` one
Snapshot).  The device arrays, neighbour list, step loop, CUDA graph capture, thermo reductions
and the run loop with attached operations (:mod:`warplane.triggers`) live in the engine;
:class:`warplane.Ensemble` is the other face, for R systems.

State between steps is (x_n, v_{n-1/2}) -- see :mod:`warplane.kernels` for the update equations.
"""

from __future__ import annotations

import numpy as np

from typing import Callable

from .engine import PROTOCOL_CHUNK, STATE_FORMAT, THERMO_SUMS, Engine  # noqa: F401 (re-exported)
from .errors import MAX_STEP, ProtocolInterrupted, SimulationError  # noqa: F401 (re-exported)
from .plan import GRAPH_BLOCK  # noqa: F401 (re-exported)
from .steppers.graphs import CHECK_EVERY, MAX_MOVE  # noqa: F401 (re-exported)
from .face import Face
from .params import Params
from .state import Snapshot

__all__ = ["Simulation", "SimulationError", "ProtocolInterrupted"]


class Simulation(Face):
    """One system of the paper's model (eq. cov) on a Warp device.

    The constructor runs the paper's initial protocol: random species on square-lattice sites,
    speed ``|v| = v_init`` in random directions, ``init_steps`` steps with a_x = a_y = V0 = 0.
    Time and step count start at 0 after it.  To start from a given state use
    :meth:`from_snapshot` or :meth:`from_state_dict`.

    Parameters
    ----------
    params : warplane.Params
        The model and run parameters (N, L, V0, friction_ratio, dt, potential, ...); anything
        else raises ``ValueError``.
    device : str, optional
        Warp device: "cpu" (default), "cuda" or "cuda:0", ...; an unknown device, or CUDA on a
        machine without it, raises ``ValueError``.
    seed : int, optional
        Seed of the initial protocol (lattice sites, species, velocity directions); a
        non-negative integer, default 0.
    precision : str, optional
        "float64" or "float32"; default None: float64 on CPU, float32 on CUDA.
    skin : float, optional
        Verlet-list skin in sigma (list radius = cut-off + skin), in [0, 2 * cutoff]; default 0.4.
    graph_block : int, optional
        Steps per captured CUDA graph and per replica-block launch, an integer >= 2 (rounded up
        to a multiple of ``CHECK_EVERY`` = 4); default None: 200 a graph, ``warplane.plan.LAUNCH_STEPS`` (5000)
        a launch of the replica blocks.  Used on CUDA only; the trajectory does not depend on it.
    neighbor_builder : str, optional
        Neighbour-list builder, "hashgrid" or "cells" (see :mod:`warplane.neighbors`); default
        None: "cells" (the faster on every device; same trajectory).
    sort_every : int, optional
        Steps between spatial sorts of the particles along a Hilbert curve (better memory
        locality; on CUDA rounded up to whole graph blocks), an integer >= 0 (0: never); default
        None: the plan's (:func:`warplane.plan.plan_for`: on for large systems on the graph path).
        Read-outs keep the original particle order, and the trajectory is the unsorted run's, bit
        for bit (neighbour rows are sorted by the particles' tags, :mod:`warplane.sorting`).
    step_path : str or warplane.plan.Plan, optional
        How the steps are launched (see :mod:`warplane.plan`): "auto" (default: the plan measured
        fastest for the size, the replicas and the device, :func:`warplane.plan.plan_for`), "graph"
        (captured CUDA graphs), "blocks" (a thread block or cluster a replica, many steps a launch),
        or an explicit :class:`~warplane.plan.Plan`.  Same trajectory on every path, bit for bit;
        the plan taken is ``sim.engine.plan``.
    should_stop : callable, optional
        ``should_stop() -> bool``, polled between chunks of ``PROTOCOL_CHUNK`` (200) steps of the
        initial protocol; when it returns True the constructor raises
        :class:`~warplane.ProtocolInterrupted` (e.g. on Ctrl-C).  Default None: never polled.
    """

    _one_system = True

    def __init__(self, params: Params, device: str = "cpu", seed: int = 0, precision: str | None = None,
                 skin: float = 0.4, graph_block: int | None = None, neighbor_builder: str | None = None,
                 should_stop: Callable[[], bool] | None = None, sort_every: int | None = None,
                 step_path: str = "auto"):
        self._engine = Engine.initial([params], [seed], device=device, precision=precision, skin=skin,
                                      graph_block=graph_block, neighbor_builder=neighbor_builder,
                                      should_stop=should_stop, sort_every=sort_every, step_path=step_path)

    @classmethod
    def from_snapshot(cls, params: Params, snapshot: Snapshot, device: str = "cpu",
                      precision: str | None = None, skin: float = 0.4, graph_block: int | None = None,
                      seed: int = 0, neighbor_builder: str | None = None, sort_every: int | None = None,
                      step_path: str = "auto") -> "Simulation":
        """Start from a given state (no initial protocol); time and step are taken from the snapshot.

        Parameters
        ----------
        params : warplane.Params
            The model parameters; ``params.N`` and ``params.L`` must match the snapshot's, else
            ``ValueError``.
        snapshot : warplane.Snapshot
            The state: positions, velocities v_n, species (exactly half s = +1), box side L,
            step and image counts.
        device : str, optional
            Warp device, "cpu" (default) or "cuda", "cuda:0", ...
        precision : str, optional
            "float64" or "float32"; default None: float64 on CPU, float32 on CUDA.
        skin : float, optional
            Verlet-list skin in sigma, in [0, 2 * cutoff]; default 0.4.
        graph_block : int, optional
            As in the constructor (default None: 200 a graph, ``warplane.plan.LAUNCH_STEPS`` (5000) a
            replica-block launch).  CUDA only.
        seed : int, optional
            Seed recorded with the state (:attr:`seed`); a non-negative integer, default 0.  No
            random numbers are drawn from it here.
        neighbor_builder : str, optional
            "hashgrid" or "cells"; default None: "cells" (the faster on every device; same trajectory).
        sort_every : int, optional
            Steps between spatial sorts of the particles (integer >= 0, 0: never); default None: the
            plan's.
        step_path : str, optional
            "auto" (default), "graph" or "blocks": as for :class:`Simulation`.

        Returns
        -------
        Simulation
        """
        return cls._wrap(Engine.from_snapshots([params], [snapshot], [seed], device=device, precision=precision,
                                               skin=skin, graph_block=graph_block,
                                               neighbor_builder=neighbor_builder, sort_every=sort_every,
                                               step_path=step_path))

    @classmethod
    def _check_engine(cls, engine: Engine) -> Engine:
        if engine.R != 1:
            raise ValueError(f"this state holds {engine.R} replicas: restore it with warplane.Ensemble.from_state_dict")
        return engine

    def __repr__(self) -> str:
        p, e = self.params, self._engine
        return (f"<{type(self).__name__} N={e.n} L={p.L:g} V0={p.V0:g} friction_ratio={p.friction_ratio:g} "
                f"step={e.step} t={e.time:g} device={e.device!r} precision={e.precision!r}>")

    # ------------------------------------------------------------------ read-out (scalars)
    @property
    def params(self) -> Params:
        """The system's :class:`warplane.Params`."""
        return self._engine.params[0]

    @property
    def seed(self) -> int:
        """Seed of the initial protocol (or the one given to :meth:`from_snapshot`)."""
        return self._engine.seeds[0]

    def snapshot(self) -> Snapshot:
        """Host copy of the current state (positions in [0, L), v_n at the current step)."""
        return self._engine.snapshot(0)

    def forces(self) -> np.ndarray:
        """Conservative pair forces -sum_j dphi/dx_i at the current positions, (N, 2) float64."""
        return self._engine.forces(0)

    def potential_energy(self) -> float:
        """Total pair energy sum_{i<j} phi(r_ij) at the current positions."""
        return float(self._engine.potential_energies()[0])

    def kinetic_energy(self) -> float:
        """sum_i m v_i^2 / 2 at the current step."""
        return float(self._engine.kinetic_energies()[0])

    def thermo(self) -> dict:
        """Device-reduced scalars: kinetic and potential energy, drift velocity u_d = (1/N) sum s_i u_i
        (paper, Discussion), mean velocity, and the order parameters (eq. def-phi)."""
        return self._engine.thermo_row(0)

    def order_parameter(self, axis: str = "x") -> float:
        """The order parameter Phi of eq. (def-phi), reduced on the device.

        The box is cut into strips of width ~sigma (``round(L / sigma)`` strips) parallel to
        ``axis``; Phi is near 1 when the species are segregated into such strips and near 0 when
        mixed.

        Parameters
        ----------
        axis : str, optional
            "x" (default): strips parallel to the drive, the lane order of the paper; "y": strips
            perpendicular to it (jammed bands).  Anything else raises ``ValueError``.

        Returns
        -------
        float
            The instantaneous Phi, in [0, 1] (eq. def-phi without its time average, which is
            left to the caller, e.g. :class:`warplane.analysis.Recorder`).
        """
        return float(self._engine.order_parameters(axis)[0])
