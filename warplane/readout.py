"""The engine's read-outs: host copies of the state (snapshots, forces), the named thermo
reductions on the device, and the exact state (``state_dict`` and its restore).

:class:`Readouts` is a part of :class:`warplane.engine.Engine`: it reads the engine's
:class:`~warplane.device_state.DeviceState` (through the particle order of :mod:`warplane.sorting`).  Read-outs are per replica (arrays of length R, or
an explicit replica index); the faces :class:`warplane.Simulation` and :class:`warplane.Ensemble`
turn them into scalars or keep the arrays.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .device_state import np_dtype as _np_dtype
from .kernels import THERMO_COLUMNS
from .neighbors import row_first
from .state import Snapshot
from .validation import require_int

__all__ = ["Readouts", "STATE_FORMAT", "THERMO_SUMS"]

STATE_FORMAT = "warplane-state-1"
#: Record type of the per-replica thermo sums (:meth:`Engine._reduce`): one float64 field per
#: column of :data:`warplane.kernels.THERMO_COLUMNS` (sum_u2, sum_v2, sum_su, sum_u, sum_v, pair_energy).
THERMO_SUMS = np.dtype([(name, np.float64) for name in THERMO_COLUMNS])


def _with_z(x: np.ndarray) -> np.ndarray:
    """(n, 2) positions as the (n, 3) array with z = 0 that state dicts and checkpoints hold."""
    return np.column_stack([x, np.zeros(x.shape[0], dtype=x.dtype)])


def _xy(x, npd) -> np.ndarray:
    """The (n, 2) positions of a state dict's (n, 3) array with z = 0 (or of an (n, 2) one), as ``npd``."""
    return np.ascontiguousarray(np.asarray(x)[:, :2], dtype=npd)


class Readouts:
    """The read-outs and exact state of a :class:`DeviceState` in the order of ``order``."""

    def __init__(self, state, order, graph_block: int):
        self.s = state
        self._order = order
        self._graph_block = graph_block  # what a state dict records (warplane.plan.Plan.graph_block)

    def check_replica(self, replica) -> int:
        return require_int("replica", replica, low=0, high=self.s.R - 1)

    def _host_arrays(self):
        """Positions, velocities, species and image counts of all replicas, in the original particle
        order: one device-to-host copy of each array."""
        self.s.finish()
        un = self._order.to_original
        x = un(self.s.x[self.s.parity].numpy()[:, :2].astype(np.float64))
        v = un(self.s.v.numpy().astype(np.float64))
        return x, v, un(self.s.species.numpy()), un(self.s.image.numpy())

    def _replica_snapshot(self, r: int, x, v, species, images) -> Snapshot:
        sl = slice(r * self.s.n, (r + 1) * self.s.n)
        return Snapshot(x[sl], v[sl], species[sl].copy(), self.s.params[r].L, self.s.time, self.s.step,
                        images[sl].copy())

    def snapshot(self, replica: int) -> Snapshot:
        """Host copy of one replica's state (positions in [0, L), v_n at the current step)."""
        r = self.check_replica(replica)
        return self._replica_snapshot(r, *self._host_arrays())

    def snapshots(self) -> list[Snapshot]:
        """Host copies of all replicas (one device-to-host copy of each array)."""
        arrays = self._host_arrays()
        return [self._replica_snapshot(r, *arrays) for r in range(self.s.R)]

    def forces(self, replica: int) -> np.ndarray:
        """Conservative pair forces -sum_j dphi/dx_i of one replica at the current positions, (n, 2) float64."""
        r = self.check_replica(replica)
        self.s.finish()
        return self._order.to_original(self.s.f.numpy())[r * self.s.n:(r + 1) * self.s.n].astype(np.float64)

    def _reduce(self) -> np.ndarray:
        """Per replica, the device-reduced sums as a record array of shape (R,) with the fields of
        THERMO_SUMS: sum_u2, sum_v2, sum_su (sum s u), sum_u, sum_v, pair_energy (float64)."""
        self.s.finish()
        out = wp.zeros((self.s.R, len(THERMO_COLUMNS)), dtype=wp.float64, device=self.s.device)
        wp.launch(self.s.k.sum_kinetic, dim=self.s.N, inputs=[self.s.v, self.s.species, self.s.e, self.s.n, out],
                  device=self.s.device)
        return out.numpy().copy().view(THERMO_SUMS)[:, 0]

    def _order_parameters(self) -> np.ndarray:
        """Per replica: [Phi with strips parallel to x, Phi with strips parallel to y] (device reduction)."""
        p = self.s.params[0]
        ns = max(1, int(round(p.L / p.sigma)))
        counts = wp.zeros((self.s.R, 2, 2 * ns), dtype=int, device=self.s.device)
        out = wp.zeros((self.s.R, 2, 2), dtype=wp.float64, device=self.s.device)
        wp.launch(self.s.k.strip_counts, dim=self.s.N,
                  inputs=[self.s.x[self.s.parity], self.s.species, self.s.n, self.s.k.dtype(p.L / ns), ns, counts],
                  device=self.s.device)
        wp.launch(self.s.k.strip_order, dim=(self.s.R, 2, ns), inputs=[counts, out], device=self.s.device)
        o = out.numpy()
        return o[:, :, 0] / np.maximum(o[:, :, 1], 1.0)

    def potential_energies(self) -> np.ndarray:
        """Per replica: total pair energy sum_{i<j} phi(r_ij) at the current positions, shape (R,)."""
        return self._reduce()["pair_energy"]

    def kinetic_energies(self) -> np.ndarray:
        """Per replica: sum_i m v_i^2 / 2 at the current step, shape (R,)."""
        red = self._reduce()
        return 0.5 * self.s.params[0].mass * (red["sum_u2"] + red["sum_v2"])

    def order_parameters(self, axis: str = "x") -> np.ndarray:
        """Per replica: Phi (eq. def-phi) with strips of width sigma parallel to ``axis`` ("x":
        lanes; "y": jammed), shape (R,)."""
        if axis not in ("x", "y"):
            raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
        return self._order_parameters()[:, 0 if axis == "x" else 1]

    def thermo(self) -> dict:
        """The named thermo columns, device-reduced: kinetic and potential energy, drift velocity
        u_d = (1/N) sum s_i u_i (paper, Discussion), mean velocity, and the order parameters (eq.
        def-phi); each an array of length R.  ``step`` and ``time`` (shared) are scalars."""
        red = self._reduce()
        phi = self._order_parameters()
        n = self.s.n
        kx = 0.5 * self.s.params[0].mass * red["sum_u2"]
        ky = 0.5 * self.s.params[0].mass * red["sum_v2"]
        pe = np.ascontiguousarray(red["pair_energy"])
        return {
            "step": self.s.step,
            "time": self.s.time,
            "kinetic_energy": kx + ky,
            "kinetic_energy_x": kx,
            "kinetic_energy_y": ky,
            "potential_energy": pe,
            "total_energy": kx + ky + pe,
            "drift_velocity": red["sum_su"] / n,
            "mean_u": red["sum_u"] / n,
            "mean_v": red["sum_v"] / n,
            "order_parameter": np.ascontiguousarray(phi[:, 0]),
            "order_parameter_y": np.ascontiguousarray(phi[:, 1]),
        }

    def thermo_row(self, replica: int) -> dict:
        """One replica's :meth:`thermo` columns as scalars."""
        r = self.check_replica(replica)
        return {k: (v[r] if isinstance(v, np.ndarray) else v) for k, v in self.thermo().items()}

    # ------------------------------------------------------------------ exact state
    def state_dict(self, replica: int | None = None) -> dict:
        """Everything needed to continue bit for bit: internal (x_n, v_{n-1/2}), images, species,
        step, params, seeds, precision, skin, sort_every (arrays in the original particle order; after
        a spatial sort also ``tag``, the slot order to restore, :mod:`warplane.sorting`); of every
        replica, or of ``replica`` alone (a state of
        one system, which continues as that replica does).  The neighbour list is not stored: a restored
        simulation rebuilds it before its first step, which leaves the trajectory unchanged bit for
        bit (rows are sorted, so the forces do not depend on when the list was built), and keeps
        checkpoints small (the list is ~20x the size of the positions)."""
        nl = self.s.nlist
        reps = range(self.s.R) if replica is None else [self.check_replica(replica)]
        sl = slice(reps[0] * self.s.n, (reps[-1] + 1) * self.s.n)
        un = self._order.to_original  # arrays in the original particle order; 'tag' gives the slots
        return {
            "format": STATE_FORMAT,
            "params": [self.s.params[r].to_dict() for r in reps],
            "seeds": [self.s.seeds[r] for r in reps],
            "precision": self.s.precision,
            "skin": nl.skin,
            "graph_block": self._graph_block,
            "step": self.s.step,
            # (n, 3) with z = 0, the layout of every checkpoint since the first (the engine holds vec2)
            "x": _with_z(un(self.s.x[self.s.parity].numpy())[sl]),
            "vh": un(self.s.vh.numpy())[sl].copy(),
            "image": un(self.s.image.numpy())[sl].copy(),
            "species": un(self.s.species.numpy())[sl].copy(),
            **self._order.state(sl),
        }

    def restore(self, state: dict) -> None:
        nl = self.s.nlist
        npd = _np_dtype(self.s.k.dtype)
        if state["x"].shape[0] != self.s.N:
            raise ValueError("state arrays do not match the parameters' particle number")
        self.s.parity = 0
        a = self._order.load(state, {k: state[k] for k in ("x", "vh", "image", "species")})  # into slot order
        self.s.x[0].assign(_xy(a["x"], npd))
        self.s.vh.assign(np.asarray(a["vh"], dtype=npd))
        self.s.image.assign(np.asarray(a["image"], dtype=np.int32))
        self.s.species.assign(np.asarray(a["species"], dtype=np.int8))
        if "nbr" in state:       # checkpoints of the first format version hold the list: use it as it was
            if state["nbr"].shape[0] != nl.capacity:
                nl.capacity = int(state["nbr"].shape[0])
                nl.nbr = wp.zeros((nl.capacity, self.s.N), dtype=int, device=self.s.device)
            nl.nbr.assign(np.asarray(state["nbr"], dtype=np.int32))
            nl.count.assign(np.asarray(state["nbr_count"], dtype=np.int32))
            nl.first.assign(row_first(state["nbr"], state["nbr_count"]))
            nl.x_build.assign(_xy(state["x_build"], npd))
            self.s.rebuild.assign(np.array([state["rebuild"]], dtype=np.int32))
        else:
            self.s.rebuild.fill_(1)
        self.s.status.zero_()
        self.s.step = int(state["step"])
