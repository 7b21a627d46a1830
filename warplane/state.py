"""Host-side state: the :class:`Snapshot` and the paper's initial configuration.

No kernels run here.  The initial protocol of the paper (Model section) is

1. particles placed randomly on the sites of a square lattice (random species labels, half s=+1);
2. |v_i| = v_init in uniformly random directions;
3. ``init_steps`` steps of undamped, undriven integration (a_x = a_y = V0 = 0) -- done by the
   simulation, see :class:`warplane.Simulation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .params import Params

__all__ = ["Snapshot", "lattice_configuration"]


@dataclass
class Snapshot:
    """One instantaneous state, as host numpy arrays.

    The arrays are converted (copied where needed) to contiguous float64 / int8 / int32 and checked:
    a wrong shape, a species other than +1 / -1 or a non-finite position or velocity raises
    ``ValueError``.

    Parameters
    ----------
    positions : array_like
        Shape (N, 2).  Particle positions x_i, in sigma, wrapped into [0, L) (stored as float64).
    velocities : array_like
        Shape (N, 2).  Particle velocities v_i = (u_i, v_i) of eq. (cov), in sqrt(epsilon / m) (float64).
    species : array_like
        Shape (N,).  Drive label s_i of eq. (cov): +1 (driven to +x) or -1 (driven to -x) (stored as int8).
    L : float
        Side of the periodic square box, in sigma.
    time : float, default 0.0
        Simulated time since the end of the initial protocol, in sqrt(m sigma^2 / epsilon).
    step : int, default 0
        Time steps since the end of the initial protocol.
    images : array_like or None, default None
        Shape (N, 2).  Periodic image counters (int32): unwrapped positions = positions + images * L.
    """

    positions: np.ndarray
    velocities: np.ndarray
    species: np.ndarray
    L: float
    time: float = 0.0
    step: int = 0
    images: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64)
        self.velocities = np.ascontiguousarray(self.velocities, dtype=np.float64)
        self.species = np.ascontiguousarray(self.species, dtype=np.int8)
        self.L = float(self.L)
        n = self.positions.shape[0]
        if self.positions.shape != (n, 2):
            raise ValueError(f"snapshot 'positions' must have shape (N, 2), got {self.positions.shape}")
        if self.velocities.shape != (n, 2):
            raise ValueError(f"snapshot 'velocities' must have shape ({n}, 2), got {self.velocities.shape}")
        if self.species.shape != (n,):
            raise ValueError(f"snapshot 'species' must have shape ({n},), got {self.species.shape}")
        if not np.all(np.abs(self.species) == 1):
            raise ValueError("snapshot 'species' must contain only +1 and -1")
        if not (np.all(np.isfinite(self.positions)) and np.all(np.isfinite(self.velocities))):
            raise ValueError("snapshot 'positions' and 'velocities' must be finite")
        if self.images is not None:
            self.images = np.ascontiguousarray(self.images, dtype=np.int32).reshape(n, 2)

    @property
    def N(self) -> int:
        """Number of particles, ``positions.shape[0]``."""
        return self.positions.shape[0]

    def unwrapped_positions(self) -> np.ndarray:
        """Positions with the periodic images added back (for displacements / diffusion).

        Returns
        -------
        numpy.ndarray
            Shape (N, 2): positions + images * L, in sigma.  ``ValueError`` if the snapshot has no ``images``.
        """
        if self.images is None:
            raise ValueError("this snapshot carries no image counters")
        return self.positions + self.images * self.L

    def copy(self) -> "Snapshot":
        """A deep copy (new arrays)."""
        return Snapshot(self.positions.copy(), self.velocities.copy(), self.species.copy(), self.L,
                        self.time, self.step, None if self.images is None else self.images.copy())


def lattice_configuration(params: Params, rng: np.random.Generator) -> Snapshot:
    """Paper's initial state before the undamped relaxation: random species on square-lattice sites.

    The lattice has ceil(sqrt(N))^2 sites of spacing L / ceil(sqrt(N)), offset by half a spacing;
    when N is smaller than the number of sites, N sites are drawn at random.  Half the particles get
    s = +1, half s = -1, in random order.  Velocities have magnitude ``v_init`` and uniformly random
    directions.

    Parameters
    ----------
    params : Params
        The state point; reads ``N``, ``L`` and ``v_init``.
    rng : numpy.random.Generator
        Source of the random site choice, species order and velocity directions.

    Returns
    -------
    Snapshot
        ``time = 0``, ``step = 0``, ``images`` all zero.
    """
    n = params.N
    side = math.ceil(math.sqrt(n))
    a = params.L / side
    ix, iy = np.meshgrid(np.arange(side), np.arange(side), indexing="ij")
    sites = np.stack([ix.ravel(), iy.ravel()], axis=1).astype(np.float64) * a + 0.5 * a
    if sites.shape[0] > n:
        sites = sites[np.sort(rng.choice(sites.shape[0], size=n, replace=False))]
    species = np.repeat(np.array([1, -1], dtype=np.int8), n // 2)
    species = rng.permutation(species)
    angle = rng.uniform(0.0, 2.0 * np.pi, size=n)
    velocities = params.v_init * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return Snapshot(sites, velocities, species, params.L, 0.0, 0, np.zeros((n, 2), np.int32))
