"""The engine's device state: the arrays of R replicas, the ping-pong parity, the step count, and
the one place where kernel arguments are built.

State between steps is (x_n, v_{n-1/2}) (see :mod:`warplane.kernels` for the update equations).
Particle i belongs to replica i // n; the per-replica parameters (V0, a_x, a_y) live in device
arrays that the kernels index, so every replica runs in the same launches and follows the
trajectory of its system run alone.  The steppers (:mod:`warplane.steppers`), the spatial sort
(:mod:`warplane.sorting`) and the read-outs (:mod:`warplane.readout`) work on this object; the
argument lists of the pair kernels, of the step kernel and of the replica-block kernel are built by
its methods :meth:`pair_args`, :meth:`step_args` and :meth:`block_args` alone.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import warp as wp

from .errors import MAX_STEP
from .kernels import ST_SIZE, get_kernels, pair_params
from .neighbors import NeighborList
from .params import Params

__all__ = ["DeviceState", "np_dtype"]


def np_dtype(dtype):
    """The numpy twin of a Warp scalar type."""
    return np.float64 if dtype == wp.float64 else np.float32


class DeviceState:
    """Device arrays of R replicas of n particles (N = R n), their parameters and step count."""

    def __init__(self, params_list: Sequence[Params], seeds: Sequence[int], device: str, precision: str, dtype,
                 skin: float, neighbor_builder: str | None):
        p0 = params_list[0]
        self.device = device
        self.precision = precision
        self.params = list(params_list)
        self.seeds = [int(s) for s in seeds]
        self.R = len(self.params)
        self.n = p0.N
        self.N = self.R * self.n
        self.step = 0
        self.parity = 0  # x[parity] holds x_n
        # the CPU's step: one thread over the particles, each pair once (False: the CUDA kernels' full
        # rows, a thread a particle; the same trajectory up to the order of the force sums)
        self.serial_step = device == "cpu"
        k = self.k = get_kernels(dtype, p0.potential)
        self.pair = pair_params(k, p0)  # the potential's parameters, one struct for every pair kernel
        N, dev = self.N, device
        self.x = [wp.zeros(N, dtype=k.pos, device=dev) for _ in range(2)]
        self.vh = wp.zeros(N, dtype=k.vec2, device=dev)
        self.v = wp.zeros(N, dtype=k.vec2, device=dev)
        self.f = wp.zeros(N, dtype=k.vec2, device=dev)
        self.e = wp.zeros(N, dtype=dtype, device=dev)
        self.image = wp.zeros(N, dtype=wp.vec2i, device=dev)
        self.f_acc = wp.zeros(N, dtype=k.vec2, device=dev)  # scatter buffer of the CPU's serial pair loop
        self.species = wp.zeros(N, dtype=wp.int8, device=dev)
        self.rebuild = wp.ones(1, dtype=int, device=dev)
        self.status = wp.zeros(ST_SIZE, dtype=int, device=dev)
        self.groups = wp.array(np.repeat(np.arange(self.R, dtype=np.int32), self.n), dtype=int, device=dev)
        # tag[i]: the original index of the particle in slot i; slot[t]: the slot of the particle tagged t
        # (the identity until a spatial sort, warplane.sorting).  Neighbour rows are sorted by tag and the
        # CPU's step runs in tag order, so the slot order never enters a sum.
        self.tag = wp.array(np.arange(N, dtype=np.int32), dtype=int, device=dev)
        self.slot = wp.array(np.arange(N, dtype=np.int32), dtype=int, device=dev)
        self.V0 = wp.zeros(self.R, dtype=dtype, device=dev)
        self.ax = wp.zeros(self.R, dtype=dtype, device=dev)
        self.ay = wp.zeros(self.R, dtype=dtype, device=dev)
        self.nlist = NeighborList(k, N, p0.L, p0.cutoff, skin, self.groups, p0.density, dev,
                                  builder=neighbor_builder, n_groups=self.R, order=(self.tag, self.slot))
        self.set_param_arrays(self.params)

    @property
    def by_tag(self) -> bool:
        """True once the slots are not the identity (a spatial sort, or a state loaded with its tags): the
        kernels' by_tag variants then run (rows sorted by tag, the CPU's step in tag order); before
        that the plain ones, whose index order is the same.  The list's flag (``nlist.by_tag``), set
        by :meth:`set_by_tag`."""
        return self.nlist.by_tag

    def set_by_tag(self, by_tag: bool) -> None:
        """Use the kernels that order the sums by tag (the slots were permuted) or the plain ones."""
        self.nlist.by_tag = bool(by_tag)

    @property
    def dtype(self):
        return self.k.dtype

    @property
    def time(self) -> float:
        return self.step * self.params[0].dt

    def set_param_arrays(self, params_list: Sequence[Params]) -> None:
        """V0, a_x, a_y of every replica into the device arrays the kernels read."""
        npd = np_dtype(self.dtype)
        for arr, key in ((self.V0, "V0"), (self.ax, "ax"), (self.ay, "ay")):
            arr.assign(np.array([getattr(p, key) for p in params_list], dtype=np.float64).astype(npd))

    # ------------------------------------------------------------------ kernel arguments
    def pair_args(self, x, v) -> list:
        """The leading arguments shared by every pair kernel (``step``, ``finish``,
        ``half_step_velocity`` and the replica-block kernel): positions, a velocity array, species,
        the neighbour list, per-replica drive and friction, n, L, the potential's parameters
        (:func:`warplane.kernels.pair_params`), dt / 2m."""
        p = self.params[0]
        d = self.dtype
        nl = self.nlist
        return [x, v, self.species, nl.nbr, nl.count, self.V0, self.ax, self.ay, self.n, d(p.L), self.pair,
                d(0.5 * p.dt / p.mass)]

    def step_args(self, parity: int, trigger: float, max_move: float) -> list:
        """The ``step`` kernel's arguments from x[parity] (``step_serial`` takes ``nlist.first`` and
        ``slot`` after them): the pair arguments, dt, the list's build positions, the rebuild trigger^2, the
        unchecked steps' move bound^2, the blow-up bound^2, x_{n+1}, images, the rebuild flag, status,
        the CPU's scatter buffer."""
        p = self.params[0]
        d = self.dtype
        nl = self.nlist
        return self.pair_args(self.x[parity], self.vh) + [
            d(p.dt), nl.x_build, d(trigger ** 2), d(max_move ** 2), d((MAX_STEP * p.sigma) ** 2),
            self.x[1 - parity], self.image, self.rebuild, self.status, self.f_acc]

    def block_args(self, steps: int, rflag, threads_per_replica: int) -> list:
        """The replica-block kernel's arguments for a launch of ``steps`` steps from the current parity."""
        p = self.params[0]
        d = self.dtype
        nl = self.nlist
        pair = self.pair_args(self.x[0], self.vh)
        return [self.x[0], self.x[1]] + pair[1:] + [
            d(p.dt), nl.x_build, d((0.5 * nl.skin) ** 2), d((MAX_STEP * p.sigma) ** 2), self.image, rflag,
            self.status, self.f_acc, self.groups, nl.dims, d(nl.cell_width), nl.cell_count, nl.cell_members,
            d(nl.r_list), nl.first, int(steps), self.parity, threads_per_replica, self.tag, self.slot]

    # ------------------------------------------------------------------ host-requested evaluations
    def ensure_list(self) -> None:
        """Rebuild a pending (stale) list before a host-requested force evaluation.  The next step
        would rebuild at the same positions, so the trajectory is unchanged."""
        if self.rebuild.numpy()[0]:
            self.nlist.build(self.x[self.parity], self.rebuild, self.status)

    def launch_pair(self, kernel, v_in, out) -> None:
        """A pair kernel (``half_step_velocity``) at the current positions: ``out`` from ``v_in``."""
        self.ensure_list()
        wp.launch(kernel, dim=self.N, inputs=self.pair_args(self.x[self.parity], v_in) + [out], device=self.device)

    def finish(self) -> None:
        """v_n, the pair forces and energies at the current step (``finish`` kernel)."""
        self.ensure_list()
        wp.launch(self.k.finish, dim=self.N, inputs=self.pair_args(self.x[self.parity], self.vh) +
                  [self.v, self.f, self.e], device=self.device)

    def derive_half_step(self) -> None:
        """v_{n-1/2} from v_n with the current friction and drive."""
        self.launch_pair(self.k.half_step_velocity, self.v, self.vh)
