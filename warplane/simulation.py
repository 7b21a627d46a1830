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

from .engine import (CHECK_EVERY, MAX_MOVE, MAX_STEP, PROTOCOL_CHUNK, STATE_FORMAT, THERMO_SUMS, Engine,  # noqa: F401
                     Face, ProtocolInterrupted, SimulationError)
from .params import Params
from .state import Snapshot

__all__ = ["Simulation", "SimulationError", "ProtocolInterrupted"]


class Simulation(Face):
    """One system of the paper's model (eq. cov) on a Warp device.

    Parameters
    ----------
    params : :class:`warplane.Params`
    device : "cpu" (default) or "cuda:0"
    seed : seed of the initial protocol (lattice sites, species, velocity directions)
    precision : "float64" / "float32"; default float64 on CPU, float32 on CUDA
    skin : Verlet-list skin in sigma (list radius = cut-off + skin)
    graph_block : steps per captured CUDA graph (rounded up to a multiple of CHECK_EVERY; CUDA only)
    neighbor_builder : "hashgrid" (default on CPU) or "cells" (default on CUDA), see neighbors.py
    should_stop : optional callable polled between chunks of ``PROTOCOL_CHUNK`` steps of the initial protocol;
        when it returns True the constructor raises :class:`ProtocolInterrupted` (e.g. on Ctrl-C)

    The constructor runs the paper's initial protocol: random species on square-lattice sites,
    |v| = v_init in random directions, ``init_steps`` steps with a_x = a_y = V0 = 0.  Time and
    step count start at 0 after it.
    """

    def __init__(self, params: Params, device: str = "cpu", seed: int = 0, precision: str | None = None,
                 skin: float = 0.4, graph_block: int = 200, neighbor_builder: str | None = None,
                 should_stop: Callable[[], bool] | None = None):
        self._engine = Engine.initial([params], [seed], device=device, precision=precision, skin=skin,
                                      graph_block=graph_block, neighbor_builder=neighbor_builder,
                                      should_stop=should_stop)

    @classmethod
    def from_snapshot(cls, params: Params, snapshot: Snapshot, device: str = "cpu",
                      precision: str | None = None, skin: float = 0.4, graph_block: int = 200,
                      seed: int = 0, neighbor_builder: str | None = None) -> "Simulation":
        """Start from a given state (no initial protocol); time and step are taken from the snapshot."""
        return cls._wrap(Engine.from_snapshots([params], [snapshot], [seed], device=device, precision=precision,
                                               skin=skin, graph_block=graph_block,
                                               neighbor_builder=neighbor_builder))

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
        return self._engine.params[0]

    @property
    def seed(self) -> int:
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
        """Phi (eq. def-phi) with strips of width sigma parallel to ``axis`` ("x": lanes; "y": jammed)."""
        return float(self._engine.order_parameters(axis)[0])
