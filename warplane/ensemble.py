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

from .engine import Engine
from .face import Face
from .params import Params
from .state import Snapshot

__all__ = ["Ensemble"]


class Ensemble(Face):
    """R replicas of the paper's model (eq. cov) run together in the same arrays and launches.

    The constructor runs the paper's initial protocol for every replica (as
    :class:`warplane.Simulation` does for one).  Operations attached with :meth:`attach` are
    called with the ensemble; writers of one system (GSDWriter, MovieWriter.capture, Recorder,
    save_checkpoint of a replica) need an explicit ``replica=``.  Read-outs are arrays of length R.

    Parameters
    ----------
    params : sequence of warplane.Params
        One parameter set per replica (R >= 1).  All must share N, L, density, mass, sigma,
        epsilon, dt and the potential (kappa, cut-off); only V0, a_x, friction_ratio and the
        seed may differ, else ``ValueError``.
    seeds : sequence of int, optional
        Seeds of the initial protocol, one per replica (non-negative integers); default None:
        0, 1, 2, ..., R - 1.  A length other than R raises ``ValueError``.
    device : str, optional
        Warp device, "cpu" (default) or "cuda", "cuda:0", ...
    precision : str, optional
        "float64" or "float32"; default None: float64 on CPU, float32 on CUDA.
    skin : float, optional
        Verlet-list skin in sigma (list radius = cut-off + skin), in [0, 2 * cutoff]; default 0.4.
    graph_block : int, optional
        Steps per captured CUDA graph and per replica-block launch, an integer >= 2 (rounded up to
        a multiple of 4); default None: 200 a graph, ``warplane.plan.LAUNCH_STEPS`` (5000) a launch of
        the replica blocks.  CUDA only; the trajectory does not depend on it.
    neighbor_builder : str, optional
        "hashgrid" or "cells" (see :mod:`warplane.neighbors`); default None: "cells" (the
        faster on every device; same trajectory).
    sort_every : int, optional
        Steps between spatial sorts of the particles along a Hilbert curve (better memory
        locality; per replica, on CUDA rounded up to whole graph blocks), an integer >= 0 (0:
        never); default None: the plan's (:func:`warplane.plan.plan_for`).  Read-outs keep the
        original particle order, and the trajectory is the unsorted run's, bit for bit
        (:mod:`warplane.sorting`).
    step_path : str or warplane.plan.Plan, optional
        How the steps are launched (see :mod:`warplane.plan`): "auto" (default: the plan measured
        fastest for the size, the replicas and the device, :func:`warplane.plan.plan_for`), "graph"
        (captured CUDA graphs), "blocks" (a thread block or cluster a replica, many steps a launch),
        or an explicit :class:`~warplane.plan.Plan`.  Same trajectory on every path, bit for bit;
        the plan taken is ``sim.engine.plan``.
    should_stop : callable, optional
        ``should_stop() -> bool``, polled between chunks of 200 protocol steps; True raises
        :class:`~warplane.ProtocolInterrupted`.  Default None: never polled.
    """

    def __init__(self, params: Sequence[Params], seeds: Sequence[int] | None = None, device: str = "cpu",
                 precision: str | None = None, skin: float = 0.4, graph_block: int | None = None,
                 neighbor_builder: str | None = None, should_stop=None, sort_every: int | None = None,
                 step_path: str = "auto"):
        params = list(params)
        seeds = list(range(len(params))) if seeds is None else list(seeds)
        if len(seeds) != len(params):
            raise ValueError(f"seeds must have one entry per replica ({len(params)}), got {len(seeds)}")
        self._engine = Engine.initial(params, seeds, device=device, precision=precision, skin=skin,
                                      graph_block=graph_block, neighbor_builder=neighbor_builder,
                                      should_stop=should_stop, sort_every=sort_every, step_path=step_path)

    @classmethod
    def grid(cls, base: Params, V0: Sequence[float], friction_ratio: Sequence[float], seeds_per_point: int = 1,
             first_seed: int = 0, **kwargs) -> "Ensemble":
        """All combinations of V0 x friction_ratio (x seeds), in row-major order (V0 slowest).

        Replica ``(i * len(friction_ratio) + j) * seeds_per_point + k`` has ``V0[i]``,
        ``friction_ratio[j]`` and seed ``first_seed`` + that index.

        Parameters
        ----------
        base : warplane.Params
            Parameters of every replica apart from V0 and friction_ratio.
        V0 : sequence of float
            Driving speeds V0 (units sqrt(epsilon/m)), each checked by :class:`warplane.Params`.
        friction_ratio : sequence of float
            Friction ratios a_y / a_x, each checked by :class:`warplane.Params`.
        seeds_per_point : int, optional
            Replicas (consecutive seeds) per (V0, friction_ratio) point; default 1.
        first_seed : int, optional
            Seed of the first replica, a non-negative integer; default 0.
        **kwargs : Any
            Passed to the constructor (device, precision, skin, graph_block, neighbor_builder,
            should_stop, sort_every).

        Returns
        -------
        Ensemble
            ``len(V0) * len(friction_ratio) * seeds_per_point`` replicas.
        """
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
        """The replicas' seeds of the initial protocol, one per replica."""
        return self._engine.seeds

    def snapshot(self, replica: int = 0) -> Snapshot:
        """Host copy of one replica's state (positions in [0, L), v_n at the current step).

        Parameters
        ----------
        replica : int, optional
            Replica index in [0, R - 1]; default 0.  Anything else raises ``ValueError``.

        Returns
        -------
        warplane.Snapshot
        """
        return self._engine.snapshot(replica)

    def snapshots(self) -> list[Snapshot]:
        """Host copies of all replicas (one device-to-host copy)."""
        return self._engine.snapshots()

    def forces(self, replica: int = 0) -> np.ndarray:
        """Conservative pair forces -sum_j dphi/dx_i of one replica at the current positions.

        phi is the chosen pair potential (``params.potential``; eq. (wca) for the default "wca").

        Parameters
        ----------
        replica : int, optional
            Replica index in [0, R - 1]; default 0.

        Returns
        -------
        numpy.ndarray
            Shape (N, 2), float64, units epsilon/sigma.
        """
        return self._engine.forces(replica)

    def thermo(self) -> dict:
        """Device-reduced scalars per replica: each value is an array of length R (``step`` and
        ``time``, shared, are scalars)."""
        return self._engine.thermo()

    def order_parameters(self, axis: str = "x") -> np.ndarray:
        """The order parameter Phi of eq. (def-phi) of every replica, reduced on the device.

        Instantaneous values (no time average), with ``round(L / sigma)`` strips of width ~sigma
        parallel to ``axis``.  ``order_parameter`` is the same method.

        Parameters
        ----------
        axis : str, optional
            "x" (default): strips parallel to the drive (lanes); "y": perpendicular (jammed
            bands).  Anything else raises ``ValueError``.

        Returns
        -------
        numpy.ndarray
            Phi per replica, shape (R,), values in [0, 1].
        """
        return self._engine.order_parameters(axis)

    order_parameter = order_parameters

    def potential_energy(self) -> np.ndarray:
        """Pair energy of every replica, shape (R,)."""
        return self._engine.potential_energies()

    def kinetic_energy(self) -> np.ndarray:
        """Kinetic energy of every replica, shape (R,)."""
        return self._engine.kinetic_energies()
