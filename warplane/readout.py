"""The engine's read-outs: host copies of the state (snapshots, forces), the named thermo
reductions on the device, and the exact state (``state_dict`` and its restore).

:class:`Readouts` is a part of :class:`warplane.engine.Engine` (one of its bases); it holds no
state of its own and reads the engine's arrays.  Read-outs are per replica (arrays of length R, or
an explicit replica index); the faces :class:`warplane.Simulation` and :class:`warplane.Ensemble`
turn them into scalars or keep the arrays.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels import THERMO_COLUMNS
from .neighbors import row_first
from .state import Snapshot

__all__ = ["Readouts", "STATE_FORMAT", "THERMO_SUMS"]

STATE_FORMAT = "warplane-state-1"
#: Record type of the per-replica thermo sums (:meth:`Engine._reduce`): one float64 field per
#: column of :data:`warplane.kernels.THERMO_COLUMNS` (sum_u2, sum_v2, sum_su, sum_u, sum_v, pair_energy).
THERMO_SUMS = np.dtype([(name, np.float64) for name in THERMO_COLUMNS])


def _np_dtype(dtype):
    return np.float64 if dtype == wp.float64 else np.float32


def _with_z(x: np.ndarray) -> np.ndarray:
    """(n, 2) positions as the (n, 3) array with z = 0 that state dicts and checkpoints hold."""
    return np.column_stack([x, np.zeros(x.shape[0], dtype=x.dtype)])


def _xy(x, npd) -> np.ndarray:
    """The (n, 2) positions of a state dict's (n, 3) array with z = 0 (or of an (n, 2) one), as ``npd``."""
    return np.ascontiguousarray(np.asarray(x)[:, :2], dtype=npd)


class Readouts:
    """The read-outs and exact state of :class:`warplane.engine.Engine`."""

    def _host_arrays(self):
        """Positions, velocities, species and image counts of all replicas, in the original particle
        order: one device-to-host copy of each array."""
        self._finish()
        un = self._order.to_original
        x = un(self._x[self._parity].numpy()[:, :2].astype(np.float64))
        v = un(self._v.numpy().astype(np.float64))
        return x, v, un(self._species.numpy()), un(self._image.numpy())

    def _replica_snapshot(self, r: int, x, v, species, images) -> Snapshot:
        sl = slice(r * self._n, (r + 1) * self._n)
        return Snapshot(x[sl], v[sl], species[sl].copy(), self._params[r].L, self.time, self._step,
                        images[sl].copy())

    def snapshot(self, replica: int) -> Snapshot:
        """Host copy of one replica's state (positions in [0, L), v_n at the current step)."""
        r = self.check_replica(replica)
        return self._replica_snapshot(r, *self._host_arrays())

    def snapshots(self) -> list[Snapshot]:
        """Host copies of all replicas (one device-to-host copy of each array; the species and image
        counts were copied once a replica, 2 R full-array copies a call, before 2026-12-24)."""
        arrays = self._host_arrays()
        return [self._replica_snapshot(r, *arrays) for r in range(self._R)]

    def forces(self, replica: int) -> np.ndarray:
        """Conservative pair forces -sum_j dphi/dx_i of one replica at the current positions, (n, 2) float64."""
        r = self.check_replica(replica)
        self._finish()
        return self._order.to_original(self._f.numpy())[r * self._n:(r + 1) * self._n].astype(np.float64)

    def _reduce(self) -> np.ndarray:
        """Per replica, the device-reduced sums as a record array of shape (R,) with the fields of
        THERMO_SUMS: sum_u2, sum_v2, sum_su (sum s u), sum_u, sum_v, pair_energy (float64)."""
        self._finish()
        out = wp.zeros((self._R, len(THERMO_COLUMNS)), dtype=wp.float64, device=self._device)
        wp.launch(self._k.sum_kinetic, dim=self._N, inputs=[self._v, self._species, self._e, self._n, out],
                  device=self._device)
        return out.numpy().copy().view(THERMO_SUMS)[:, 0]

    def _order_parameters(self) -> np.ndarray:
        """Per replica: [Phi with strips parallel to x, Phi with strips parallel to y] (device reduction)."""
        p = self._params[0]
        ns = max(1, int(round(p.L / p.sigma)))
        counts = wp.zeros((self._R, 2, 2 * ns), dtype=int, device=self._device)
        out = wp.zeros((self._R, 2, 2), dtype=wp.float64, device=self._device)
        wp.launch(self._k.strip_counts, dim=self._N,
                  inputs=[self._x[self._parity], self._species, self._n, self._k.dtype(p.L / ns), ns, counts],
                  device=self._device)
        wp.launch(self._k.strip_order, dim=(self._R, 2, ns), inputs=[counts, out], device=self._device)
        o = out.numpy()
        return o[:, :, 0] / np.maximum(o[:, :, 1], 1.0)

    def potential_energies(self) -> np.ndarray:
        """Per replica: total pair energy sum_{i<j} phi(r_ij) at the current positions, shape (R,)."""
        return self._reduce()["pair_energy"]

    def kinetic_energies(self) -> np.ndarray:
        """Per replica: sum_i m v_i^2 / 2 at the current step, shape (R,)."""
        red = self._reduce()
        return 0.5 * self._params[0].mass * (red["sum_u2"] + red["sum_v2"])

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
        n = self._n
        kx = 0.5 * self._params[0].mass * red["sum_u2"]
        ky = 0.5 * self._params[0].mass * red["sum_v2"]
        pe = np.ascontiguousarray(red["pair_energy"])
        return {
            "step": self._step,
            "time": self.time,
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
        nl = self._nlist
        reps = range(self._R) if replica is None else [self.check_replica(replica)]
        sl = slice(reps[0] * self._n, (reps[-1] + 1) * self._n)
        un = self._order.to_original  # arrays in the original particle order; 'tag' gives the slots
        return {
            "format": STATE_FORMAT,
            "params": [self._params[r].to_dict() for r in reps],
            "seeds": [self._seeds[r] for r in reps],
            "precision": self._precision,
            "skin": nl.skin,
            "graph_block": self._graph_block,
            "step": self._step,
            # (n, 3) with z = 0, the layout of every checkpoint since the first (the engine holds vec2)
            "x": _with_z(un(self._x[self._parity].numpy())[sl]),
            "vh": un(self._vh.numpy())[sl].copy(),
            "image": un(self._image.numpy())[sl].copy(),
            "species": un(self._species.numpy())[sl].copy(),
            **self._order.state(sl),
        }

    def _restore_arrays(self, state: dict) -> None:
        nl = self._nlist
        npd = _np_dtype(self._k.dtype)
        if state["x"].shape[0] != self._N:
            raise ValueError("state arrays do not match the parameters' particle number")
        self._parity = 0
        a = self._order.load(state, {k: state[k] for k in ("x", "vh", "image", "species")})  # into slot order
        self._x[0].assign(_xy(a["x"], npd))
        self._vh.assign(np.asarray(a["vh"], dtype=npd))
        self._image.assign(np.asarray(a["image"], dtype=np.int32))
        self._species.assign(np.asarray(a["species"], dtype=np.int8))
        if "nbr" in state:       # checkpoints written before 2026-12-13 hold the list: use it as it was
            if state["nbr"].shape[0] != nl.capacity:
                nl.capacity = int(state["nbr"].shape[0])
                nl.nbr = wp.zeros((nl.capacity, self._N), dtype=int, device=self._device)
            nl.nbr.assign(np.asarray(state["nbr"], dtype=np.int32))
            nl.count.assign(np.asarray(state["nbr_count"], dtype=np.int32))
            nl.first.assign(row_first(state["nbr"], state["nbr_count"]))
            nl.x_build.assign(_xy(state["x_build"], npd))
            self._rebuild.assign(np.array([state["rebuild"]], dtype=np.int32))
        else:
            self._rebuild.fill_(1)
        self._status.zero_()
        self._step = int(state["step"])
        self._graphs.clear()
