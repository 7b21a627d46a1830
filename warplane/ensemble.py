"""Replica ensembles: R independent systems in the same arrays and the same kernel launches.

Each replica has its own V0, a_x, friction_ratio and seed; all share N, L, mass, sigma, epsilon,
dt and the potential (with its kappa and cut-off).  An :class:`Ensemble` is the face of the
replica-batch engine (:class:`warplane.engine.Engine`) with array read-outs (length R) and
per-replica snapshots; :class:`warplane.Simulation` is the face for one system.  Both run the same
engine code: a replica's trajectory is the one of the same system run alone.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .engine import Engine, Face
from .params import Params
from .state import Snapshot

__all__ = ["Ensemble"]


class Ensemble(Face):
    """R replicas run together.  ``params`` is a sequence of :class:`warplane.Params` (one per
    replica), ``seeds`` a sequence of seeds of the same length (default 0, 1, 2, ...).  Operations
    attached with :meth:`attach` are called with the ensemble; writers of one system (GSDWriter,
    MovieWriter.capture, Recorder, save_checkpoint of a replica) need an explicit ``replica=``."""

    def __init__(self, params: Sequence[Params], seeds: Sequence[int] | None = None, device: str = "cpu",
                 precision: str | None = None, skin: float = 0.4, graph_block: int = 200,
                 neighbor_builder: str | None = None, should_stop=None):
        params = list(params)
        seeds = list(range(len(params))) if seeds is None else list(seeds)
        if len(seeds) != len(params):
            raise ValueError(f"seeds must have one entry per replica ({len(params)}), got {len(seeds)}")
        self._engine = Engine.initial(params, seeds, device=device, precision=precision, skin=skin,
                                      graph_block=graph_block, neighbor_builder=neighbor_builder,
                                      should_stop=should_stop)

    @classmethod
    def grid(cls, base: Params, V0: Sequence[float], friction_ratio: Sequence[float], seeds_per_point: int = 1,
             first_seed: int = 0, **kwargs) -> "Ensemble":
        """All combinations of V0 x friction_ratio (x seeds), in row-major order (V0 slowest)."""
        params, seeds = [], []
        s = first_seed
        for v in V0:
            for fr in friction_ratio:
                for _ in range(seeds_per_point):
                    params.append(base.replace(V0=float(v), friction_ratio=float(fr)))
                    seeds.append(s)
                    s += 1
        return cls(params, seeds, **kwargs)

    def __repr__(self) -> str:
        e = self._engine
        return (f"<{type(self).__name__} replicas={e.R} N={e.n} L={e.params[0].L:g} step={e.step} "
                f"t={e.time:g} device={e.device!r} precision={e.precision!r}>")

    # ---- per-replica read-out ----------------------------------------------------------------
    @property
    def R(self) -> int:
        """Number of replicas."""
        return self._engine.R

    @property
    def params(self) -> list[Params]:
        """The replicas' parameters, one per replica."""
        return self._engine.params

    @property
    def params_list(self) -> list[Params]:
        """Same as :attr:`params`."""
        return self._engine.params

    @property
    def seeds(self) -> list[int]:
        return self._engine.seeds

    def snapshot(self, replica: int = 0) -> Snapshot:
        """Host copy of one replica's state."""
        return self._engine.snapshot(replica)

    def snapshots(self) -> list[Snapshot]:
        """Host copies of all replicas (one device-to-host copy)."""
        return self._engine.snapshots()

    def forces(self, replica: int = 0) -> np.ndarray:
        return self._engine.forces(replica)

    def thermo(self) -> dict:
        """Device-reduced scalars per replica: each value is an array of length R (``step`` and
        ``time``, shared, are scalars)."""
        return self._engine.thermo()

    def order_parameters(self, axis: str = "x") -> np.ndarray:
        """Phi (eq. def-phi) of every replica, shape (R,)."""
        return self._engine.order_parameters(axis)

    order_parameter = order_parameters

    def potential_energy(self) -> np.ndarray:
        """Pair energy of every replica, shape (R,)."""
        return self._engine.potential_energies()

    def kinetic_energy(self) -> np.ndarray:
        """Kinetic energy of every replica, shape (R,)."""
        return self._engine.kinetic_energies()
