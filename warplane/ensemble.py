"""Replica ensembles: R independent systems in the same arrays and the same kernel launches.

Each replica has its own V0, a_x, friction_ratio and seed; all share N, L, mass, sigma, epsilon,
dt and the potential (with its kappa and cut-off).  Particle i belongs to replica i // N; the
per-replica parameters live in device arrays that the kernels index, and one grouped neighbour
structure serves all replicas (HashGrid groups on CPU, per-replica cell blocks on CUDA).  The step
logic is the one of
:class:`warplane.Simulation`: a replica's trajectory is the one of the same system run alone.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .params import Params
from .simulation import Simulation, _thermo_row
from .state import Snapshot, lattice_configuration

__all__ = ["Ensemble"]


class Ensemble(Simulation):
    """R replicas run together.  ``params`` is a sequence of :class:`warplane.Params` (one per
    replica), ``seeds`` a sequence of seeds of the same length (default 0, 1, 2, ...)."""

    def __init__(self, params: Sequence[Params], seeds: Sequence[int] | None = None, device: str = "cpu",
                 precision: str | None = None, skin: float = 0.4, graph_block: int = 200,
                 neighbor_builder: str | None = None, should_stop=None):
        params = list(params)
        if seeds is None:
            seeds = list(range(len(params)))
        seeds = list(seeds)
        if len(seeds) != len(params):
            raise ValueError(f"seeds must have one entry per replica ({len(params)}), got {len(seeds)}")
        self._setup(params, seeds, device, precision, skin, graph_block, neighbor_builder)
        snaps = [lattice_configuration(p, np.random.default_rng(s)) for p, s in zip(self._params, self._seeds)]
        self._load_snapshots(snaps)
        self._initial_protocol(should_stop)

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

    @classmethod
    def from_snapshots(cls, params: Sequence[Params], snapshots: Sequence[Snapshot], device: str = "cpu",
                       precision: str | None = None, skin: float = 0.4, graph_block: int = 200,
                       neighbor_builder: str | None = None) -> "Ensemble":
        params = list(params)
        if len(snapshots) != len(params):
            raise ValueError("snapshots must have one entry per replica")
        self = cls.__new__(cls)
        self._setup(params, list(range(len(params))), device, precision, skin, graph_block, neighbor_builder)
        self._load_snapshots(list(snapshots))
        steps = {int(s.step) for s in snapshots}
        if len(steps) != 1:
            raise ValueError("all snapshots of an ensemble must be at the same step")
        self._step = steps.pop()
        return self

    # ---- per-replica read-out ----------------------------------------------------------------
    @property
    def R(self) -> int:
        """Number of replicas."""
        return self._R

    @property
    def params_list(self) -> list[Params]:
        return list(self._params)

    @property
    def seeds(self) -> list[int]:
        return list(self._seeds)

    def snapshot(self, replica: int = 0) -> Snapshot:
        """Host copy of one replica's state."""
        self._check_replica(replica)
        x, v = self._host_arrays()
        return self._replica_snapshot(replica, x, v)

    def snapshots(self) -> list[Snapshot]:
        """Host copies of all replicas (one device-to-host copy)."""
        x, v = self._host_arrays()
        return [self._replica_snapshot(r, x, v) for r in range(self._R)]

    def forces(self, replica: int = 0) -> np.ndarray:
        self._check_replica(replica)
        self._finish()
        return self._f.numpy()[replica * self._n:(replica + 1) * self._n].astype(np.float64)

    def thermo(self) -> dict:
        """Device-reduced scalars per replica: each value is an array of length R."""
        red = self._reduce()
        phi = self._order_parameters()
        rows = [_thermo_row(red[r], phi[r], self._params[r], self._n, self.time, self._step) for r in range(self._R)]
        out = {k: np.array([row[k] for row in rows]) for k in rows[0]}
        out["time"], out["step"] = self.time, self._step  # shared by all replicas
        return out

    def order_parameters(self, axis: str = "x") -> np.ndarray:
        """Phi (eq. def-phi) of every replica, shape (R,)."""
        if axis not in ("x", "y"):
            raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
        return self._order_parameters()[:, 0 if axis == "x" else 1]

    def potential_energy(self) -> np.ndarray:  # type: ignore[override]
        return self._reduce()["pair_energy"]

    def kinetic_energy(self) -> np.ndarray:  # type: ignore[override]
        red = self._reduce()
        m = self._params[0].mass
        return 0.5 * m * (red["sum_u2"] + red["sum_v2"])

    def order_parameter(self, axis: str = "x") -> np.ndarray:  # type: ignore[override]
        return self.order_parameters(axis)

    def _check_replica(self, replica: int) -> None:
        if isinstance(replica, bool) or not isinstance(replica, (int, np.integer)) or not 0 <= replica < self._R:
            raise ValueError(f"replica must be an integer in [0, {self._R - 1}], got {replica!r}")
