"""The simulation: device arrays, the step loop, graph capture on CUDA, attached operations.

A :class:`Simulation` owns the state of one system (internally: a batch of R replicas of n
particles, R = 1 here; :class:`warplane.ensemble.Ensemble` exposes R > 1 through the same code).

State between steps is (x_n, v_{n-1/2}) -- see :mod:`warplane.kernels` for the update equations.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import warp as wp

from . import _warp
from .kernels import (ERR_NONFINITE, ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, ST_SIZE, ST_UNSAFE, THERMO_COLUMNS,
                      get_kernels, pair_params)
from .limits import check_particle_arrays
from .neighbors import NeighborList
from .params import Params
from .state import Snapshot, lattice_configuration

__all__ = ["Simulation", "SimulationError", "ProtocolInterrupted"]

STATE_FORMAT = "warplane-state-1"
#: A particle that moves farther than MAX_STEP * sigma in one step stops the run (blow-up).
MAX_STEP = 0.25
#: On CUDA the rebuild request is checked every CHECK_EVERY steps inside the captured graph (a
#: conditional node costs ~5 us, as much as the step itself at N = 6400); the list then has to stay
#: valid for CHECK_EVERY - 1 unchecked steps of at most MAX_MOVE * sigma each.
CHECK_EVERY = 4
MAX_MOVE = 0.02


class SimulationError(RuntimeError):
    """A run went bad (NaN, a particle moving too fast for the neighbour list ...).

    ``step`` is the step at which it was detected (on CUDA: the end of the graph block).
    """

    def __init__(self, message: str, step: int):
        super().__init__(message)
        self.step = step

    def __reduce__(self):  # picklable (sweeps run CPU points in worker processes)
        return (type(self), (str(self), self.step))


class ProtocolInterrupted(RuntimeError):
    """``should_stop()`` turned true during the initial protocol of a :class:`Simulation`.

    ``step`` is the protocol step reached, ``steps`` the protocol's length (``init_steps``).
    """

    def __init__(self, step: int, steps: int):
        super().__init__(f"the initial protocol was stopped at step {step} of {steps}")
        self.step, self.steps = step, steps

    def __reduce__(self):
        return (type(self), (self.step, self.steps))


#: Protocol steps between two polls of ``should_stop`` (on CUDA rounded to whole graph blocks, so
#: that the steps run exactly as in one call).
PROTOCOL_CHUNK = 200


@dataclass
class _Attached:
    callback: Callable
    every: int


_COMMON = ("L", "density", "mass", "sigma", "epsilon", "dt", "potential", "kappa", "cutoff")
#: Record type of the per-replica thermo sums (:meth:`Simulation._reduce`): one float64 field per
#: column of :data:`warplane.kernels.THERMO_COLUMNS` (sum_u2, sum_v2, sum_su, sum_u, sum_v, pair_energy).
THERMO_SUMS = np.dtype([(name, np.float64) for name in THERMO_COLUMNS])


class Simulation:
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
        self._setup([params], [seed], device, precision, skin, graph_block, neighbor_builder)
        snaps = [lattice_configuration(params, np.random.default_rng(s)) for s in self._seeds]
        self._load_snapshots(snaps)
        self._initial_protocol(should_stop)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_snapshot(cls, params: Params, snapshot: Snapshot, device: str = "cpu",
                      precision: str | None = None, skin: float = 0.4, graph_block: int = 200,
                      seed: int = 0, neighbor_builder: str | None = None) -> "Simulation":
        """Start from a given state (no initial protocol); time and step are taken from the snapshot."""
        self = cls.__new__(cls)
        self._setup([params], [seed], device, precision, skin, graph_block, neighbor_builder)
        self._load_snapshots([snapshot])
        self._step = int(snapshot.step)
        return self

    def _setup(self, params_list: Sequence[Params], seeds: Sequence[int], device, precision, skin,
               graph_block, neighbor_builder=None) -> None:
        if not params_list:
            raise ValueError("at least one parameter set is needed")
        for p in params_list:
            if not isinstance(p, Params):
                raise ValueError(f"params must be a warplane.Params, got {type(p).__name__}")
        p0 = params_list[0]
        for p in params_list[1:]:
            for key in _COMMON:
                if getattr(p, key) != getattr(p0, key):
                    raise ValueError(f"all replicas must share '{key}' (got {getattr(p, key)!r} and "
                                     f"{getattr(p0, key)!r}); only V0, ax, friction_ratio and the seed may differ")
        for s in seeds:
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
                raise ValueError(f"seed must be a non-negative integer, got {s!r}")
        if isinstance(graph_block, bool) or not isinstance(graph_block, int) or graph_block < 2:
            raise ValueError(f"graph_block must be an integer >= 2, got {graph_block!r}")
        # arrays of N = R * n particles: refuse a box too large for Warp's 32-bit indexing before allocating
        check_particle_arrays(p0.L, p0.density, p0.cutoff, skin if isinstance(skin, (int, float)) else 0.4,
                              len(params_list))
        self._device = _warp.resolve_device(device)
        self._precision, dtype = _warp.resolve_precision(precision, self._device)
        self._params = list(params_list)
        self._seeds = [int(s) for s in seeds]
        self._R = len(params_list)
        self._n = p0.N
        self._N = self._R * self._n
        # a whole number of rebuild-test periods (CHECK_EVERY is even: the ping-pong parity returns)
        self._graph_block = -(-graph_block // CHECK_EVERY) * CHECK_EVERY
        self.unsafe_blocks = 0  # CUDA blocks redone with a check every step (a step > MAX_MOVE)
        self._step = 0
        self._attached: list[_Attached] = []
        k = self._k = get_kernels(dtype, p0.potential)
        self._pair = pair_params(k, p0)  # the potential's parameters, one struct for every pair kernel
        dev = self._device
        self._x = [wp.zeros(self._N, dtype=k.vec3, device=dev) for _ in range(2)]
        self._parity = 0
        self._vh = wp.zeros(self._N, dtype=k.vec2, device=dev)
        self._v = wp.zeros(self._N, dtype=k.vec2, device=dev)
        self._f = wp.zeros(self._N, dtype=k.vec2, device=dev)
        self._e = wp.zeros(self._N, dtype=dtype, device=dev)
        self._image = wp.zeros(self._N, dtype=wp.vec2i, device=dev)
        self._f_acc = wp.zeros(self._N, dtype=k.vec2, device=dev)  # scatter buffer of pair_force_serial
        self._serial_step = dev == "cpu"
        self._species = wp.zeros(self._N, dtype=wp.int8, device=dev)
        self._rebuild = wp.ones(1, dtype=int, device=dev)
        self._status = wp.zeros(ST_SIZE, dtype=int, device=dev)
        self._groups = wp.array(np.repeat(np.arange(self._R, dtype=np.int32), self._n), dtype=int, device=dev)
        self._V0 = wp.zeros(self._R, dtype=dtype, device=dev)
        self._ax = wp.zeros(self._R, dtype=dtype, device=dev)
        self._ay = wp.zeros(self._R, dtype=dtype, device=dev)
        self._nlist = NeighborList(k, self._N, p0.L, p0.cutoff, skin, self._groups, p0.density, dev,
                                   builder=neighbor_builder, n_groups=self._R)
        self._backup = None
        self._graphs: dict = {}
        self._set_param_arrays(self._params)

    def _set_param_arrays(self, params_list: Sequence[Params]) -> None:
        dt = self._k.dtype
        self._V0.assign(np.array([p.V0 for p in params_list], dtype=np.float64).astype(_np_dtype(dt)))
        self._ax.assign(np.array([p.ax for p in params_list], dtype=np.float64).astype(_np_dtype(dt)))
        self._ay.assign(np.array([p.ay for p in params_list], dtype=np.float64).astype(_np_dtype(dt)))

    def _load_snapshots(self, snaps: Sequence[Snapshot]) -> None:
        """Set x_n, v_n from host snapshots and derive v_{n-1/2} with the current parameters."""
        p0 = self._params[0]
        xs, vs, ss, ims = [], [], [], []
        for r, s in enumerate(snaps):
            if not isinstance(s, Snapshot):
                raise ValueError(f"snapshot must be a warplane.Snapshot, got {type(s).__name__}")
            if s.N != self._n:
                raise ValueError(f"snapshot has N = {s.N} particles but params give N = density * L^2 = {self._n}")
            if abs(s.L - p0.L) > 1e-12 * p0.L:
                raise ValueError(f"snapshot box L = {s.L:g} differs from params L = {p0.L:g}")
            if int(np.sum(s.species == 1)) != self._n // 2:
                raise ValueError("snapshot 'species' must have exactly half the particles s=+1")
            x = np.mod(s.positions, p0.L)
            x[x >= p0.L] = 0.0
            xs.append(np.column_stack([x, np.zeros(self._n)]))
            vs.append(s.velocities)
            ss.append(s.species)
            ims.append(s.images if s.images is not None else np.zeros((self._n, 2), np.int32))
        npd = _np_dtype(self._k.dtype)
        self._parity = 0
        self._x[0].assign(np.concatenate(xs).astype(npd))
        self._v.assign(np.concatenate(vs).astype(npd))
        self._species.assign(np.concatenate(ss).astype(np.int8))
        self._image.assign(np.concatenate(ims).astype(np.int32))
        self._nlist.build(self._x[0], self._rebuild, self._status)
        self._launch_pair(self._k.half_step_velocity, self._v, self._vh)

    def _initial_protocol(self, should_stop: Callable[[], bool] | None = None) -> None:
        steps = self._params[0].init_steps
        with warnings.catch_warnings():  # the parameters were validated (and warned about) already
            warnings.simplefilter("ignore")
            zero = [p.replace(V0=0.0, ax=0.0, friction_ratio=0.0) for p in self._params]
        self._set_param_arrays(zero)
        self._launch_pair(self._k.half_step_velocity, self._v, self._vh)
        if should_stop is None:
            self._advance(steps)
        else:
            # whole CUDA graph blocks per chunk: the blocks and the host-stepped rest run as in one call
            chunk = PROTOCOL_CHUNK if self._device == "cpu" else max(1, PROTOCOL_CHUNK // self._graph_block) * self._graph_block
            done = 0
            while done < steps:
                if done and should_stop():      # between chunks (a stop before the start is the caller's)
                    raise ProtocolInterrupted(done, steps)
                n = min(chunk, steps - done)
                self._advance(n)
                done += n
        self._switch_params(self._params)
        self._image.zero_()
        self._step = 0

    def _switch_params(self, params_list: Sequence[Params]) -> None:
        """Change the friction / drive keeping (x_n, v_n) fixed."""
        self._finish()
        self._set_param_arrays(params_list)
        self._launch_pair(self._k.half_step_velocity, self._v, self._vh)

    # ------------------------------------------------------------------ kernel launches
    def _pair_args(self, x, v) -> list:
        """The leading arguments shared by the pair kernels ``step``, ``finish`` and
        ``half_step_velocity`` (the one place they are built): positions, a velocity array, species,
        the neighbour list, per-replica drive and friction, n, L, the potential's parameters
        (:func:`warplane.kernels.pair_params`), dt / 2m."""
        p = self._params[0]
        d = self._k.dtype
        nl = self._nlist
        return [x, v, self._species, nl.nbr, nl.count, self._V0, self._ax, self._ay, self._n, d(p.L), self._pair,
                d(0.5 * p.dt / p.mass)]

    def _ensure_list(self) -> None:
        """Rebuild a pending (stale) list before a host-requested force evaluation.  The next step
        would rebuild at the same positions, so the trajectory is unchanged."""
        if self._rebuild.numpy()[0]:
            self._nlist.build(self._x[self._parity], self._rebuild, self._status)

    def _launch_pair(self, kernel, v_in, out) -> None:
        self._ensure_list()
        wp.launch(kernel, dim=self._N, inputs=self._pair_args(self._x[self._parity], v_in) + [out],
                  device=self._device)

    def _finish(self) -> None:
        self._ensure_list()
        wp.launch(self._k.finish, dim=self._N,
                  inputs=self._pair_args(self._x[self._parity], self._vh) + [self._v, self._f, self._e],
                  device=self._device)

    def _step_cmd(self, parity: int, check_every: int = 1):
        p = self._params[0]
        d = self._k.dtype
        nl = self._nlist
        x_in, x_out = self._x[parity], self._x[1 - parity]
        if check_every == 1:
            trigger, max_move = 0.5 * nl.skin, 1e30
        else:
            max_move = MAX_MOVE * p.sigma
            trigger = 0.5 * nl.skin - (check_every - 1) * max_move
            if trigger <= 0.0:
                raise ValueError(f"skin {nl.skin:g} leaves no room for {check_every - 1} unchecked steps")
        inputs = self._pair_args(x_in, self._vh) + [
            d(p.dt), nl.x_build, d(trigger ** 2), d(max_move ** 2), d((MAX_STEP * p.sigma) ** 2),
            x_out, self._image, self._rebuild, self._status, self._f_acc,
            # Warp's CPU backend runs threads in index order: there each pair is evaluated once
            1 if self._serial_step else 0]
        return wp.launch(self._k.step, dim=self._N, inputs=inputs, device=self._device, record_cmd=True)

    # ------------------------------------------------------------------ stepping
    def _advance(self, steps: int) -> None:
        """Advance ``steps`` steps (no callbacks)."""
        if steps <= 0:
            return
        if self._device == "cpu":
            self._advance_host(steps)
        else:
            self._advance_cuda(steps)

    def _advance_host(self, steps: int) -> None:
        cmds = self._cmds()
        rebuild = self._rebuild.numpy()
        status = self._status.numpy()
        for _ in range(steps):
            if rebuild[0]:
                self._nlist.build(self._x[self._parity], self._rebuild, self._status)
                cmds = self._cmds()  # capacity may have grown
            cmds[self._parity].launch()
            self._parity ^= 1
            self._step += 1
            if self._device != "cpu":
                rebuild = self._rebuild.numpy()
                status = self._status.numpy()
            if status[ST_ERROR]:
                self._raise_error(int(status[ST_ERROR]), self._step, self._step)

    def _cmds(self, check_every: int = 1):
        key = ("cmds", check_every, self._nlist.capacity,
               self._nlist.cell_capacity if self._nlist.builder == "cells" else 0)
        if key not in self._graphs:
            self._graphs[key] = [self._step_cmd(0, check_every), self._step_cmd(1, check_every)]
        return self._graphs[key]

    def _graph_check_every(self) -> int:
        """CHECK_EVERY if the skin leaves room for the unchecked steps' margin, else 1 (test every step)."""
        margin = (CHECK_EVERY - 1) * MAX_MOVE * self._params[0].sigma
        return CHECK_EVERY if 0.5 * self._nlist.skin > margin else 1

    def _graph(self, check_every: int):
        """A captured CUDA graph of graph_block steps; every ``check_every`` steps a conditional
        node rebuilds the list if the step kernel requested it (no host synchronisation)."""
        key = ("graph", check_every, self._nlist.capacity, getattr(self._nlist, "cell_capacity", 0), self._parity)
        if key not in self._graphs:
            cmds = self._cmds(check_every)
            nl = self._nlist
            with wp.ScopedCapture(device=self._device) as cap:
                for s in range(self._graph_block):
                    par = (self._parity + s) % 2
                    if s % check_every == 0:
                        wp.capture_if(self._rebuild, on_true=lambda par=par: nl.launch_build(
                            self._x[par], self._rebuild, self._status))
                    cmds[par].launch()
            self._graphs[key] = cap.graph
        return self._graphs[key]

    def _advance_cuda(self, steps: int) -> None:
        """Blocks of graph_block steps as one captured graph (rebuild test every CHECK_EVERY steps);
        a block is redone from its saved start if a list or cell overflowed (after growing it), or
        step by step with the host-driven loop (a rebuild test every step) if a particle moved more
        than MAX_MOVE in one step, which the unchecked steps do not allow."""
        B = self._graph_block
        if self._backup is None:
            self._backup = [wp.empty_like(a) for a in (self._x[0], self._vh, self._image)]
        while steps >= B:
            live = (self._x[self._parity], self._vh, self._image)
            for dst, src in zip(self._backup, live):
                wp.copy(dst, src)
            wp.capture_launch(self._graph(self._graph_check_every()))
            status = self._status.numpy()
            overflow = bool(status[ST_OVERFLOW] or status[ST_CELL_OVERFLOW])
            # after an overflow the block ran on truncated lists: a blow-up there is an artefact of
            # the missing pairs (it follows within ~50 steps), so the block is redone, not reported
            if status[ST_ERROR] and not overflow:
                self._raise_error(int(status[ST_ERROR]), self._step, self._step + B)
            unsafe = bool(status[ST_UNSAFE])
            if overflow:
                self._nlist.grow(status)
            if overflow or unsafe:
                status[ST_OVERFLOW] = status[ST_CELL_OVERFLOW] = status[ST_UNSAFE] = status[ST_ERROR] = 0
                self._status.assign(status)
                for dst, src in zip(live, self._backup):
                    wp.copy(dst, src)
                self._rebuild.fill_(1)
                if unsafe:
                    self.unsafe_blocks += 1
                    self._advance_host(B)  # advances self._step
                    steps -= B
                continue
            self._step += B
            steps -= B
        self._advance_host(steps)

    def _raise_error(self, bits: int, first: int, last: int) -> None:
        when = f"at step {last}" if first == last else f"between steps {first} and {last}"
        t = last * self._params[0].dt
        if bits & ERR_NONFINITE:
            why = "a position or velocity became NaN/inf"
        else:
            why = f"a particle moved more than {MAX_STEP} sigma in one step (the integration blew up)"
        raise SimulationError(f"simulation went bad {when} (t = {t:g}): {why}. Hint: reduce dt "
                              f"(now {self._params[0].dt:g}) or check the initial state and parameters.", last)

    def run(self, steps: int) -> "Simulation":
        """Advance ``steps`` velocity-Verlet steps, firing attached operations on their triggers."""
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise ValueError(f"steps must be a non-negative integer, got {steps!r}")
        end = self._step + int(steps)
        while self._step < end:
            nxt = end
            for a in self._attached:
                nxt = min(nxt, (self._step // a.every + 1) * a.every)
            self._advance(nxt - self._step)
            for a in self._attached:
                if self._step % a.every == 0:
                    a.callback(self)
        return self

    def attach(self, callback: Callable, every: int) -> Callable:
        """Call ``callback(sim)`` whenever the step count reaches a multiple of ``every`` during run()."""
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise ValueError(f"every must be a positive integer, got {every!r}")
        if not callable(callback):
            raise ValueError("callback must be callable")
        self._attached.append(_Attached(callback, int(every)))
        return callback

    def detach(self, callback: Callable) -> None:
        self._attached = [a for a in self._attached if a.callback != callback]

    def __repr__(self) -> str:
        p = self._params[0]
        if self._R > 1:
            return (f"<{type(self).__name__} replicas={self._R} N={self._n} L={p.L:g} step={self._step} "
                    f"t={self.time:g} device={self._device!r} precision={self._precision!r}>")
        return (f"<{type(self).__name__} N={self._n} L={p.L:g} V0={p.V0:g} friction_ratio={p.friction_ratio:g} "
                f"step={self._step} t={self.time:g} device={self._device!r} precision={self._precision!r}>")

    # ------------------------------------------------------------------ read-out
    @property
    def params(self) -> Params:
        return self._params[0]

    @property
    def device(self) -> str:
        return self._device

    @property
    def precision(self) -> str:
        return self._precision

    @property
    def seed(self) -> int:
        return self._seeds[0]

    @property
    def N(self) -> int:
        return self._n

    @property
    def step(self) -> int:
        return self._step

    @property
    def time(self) -> float:
        return self._step * self._params[0].dt

    @property
    def skin(self) -> float:
        return self._nlist.skin

    @property
    def neighbor_list_builds(self) -> int:
        """Number of Verlet-list builds so far (host-triggered ones; CUDA graph rebuilds not counted)."""
        return self._nlist.builds

    def _host_arrays(self):
        self._finish()
        x = self._x[self._parity].numpy()[:, :2].astype(np.float64)
        v = self._v.numpy().astype(np.float64)
        return x, v

    def _replica_snapshot(self, r: int, x, v) -> Snapshot:
        sl = slice(r * self._n, (r + 1) * self._n)
        return Snapshot(x[sl], v[sl], self._species.numpy()[sl].copy(), self._params[r].L, self.time,
                        self._step, self._image.numpy()[sl].copy())

    def snapshot(self) -> Snapshot:
        """Host copy of the current state (positions in [0, L), v_n at the current step)."""
        x, v = self._host_arrays()
        return self._replica_snapshot(0, x, v)

    def forces(self) -> np.ndarray:
        """Conservative pair forces -sum_j dphi/dx_i at the current positions, (N, 2) float64."""
        self._finish()
        return self._f.numpy()[: self._n].astype(np.float64)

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

    def potential_energy(self) -> float:
        """Total pair energy sum_{i<j} phi(r_ij) at the current positions."""
        return float(self._reduce()["pair_energy"][0])

    def kinetic_energy(self) -> float:
        """sum_i m v_i^2 / 2 at the current step."""
        red = self._reduce()[0]
        return float(0.5 * self._params[0].mass * (red["sum_u2"] + red["sum_v2"]))

    def thermo(self) -> dict:
        """Device-reduced scalars: kinetic and potential energy, drift velocity u_d = (1/N) sum s_i u_i
        (paper, Discussion), mean velocity, and the order parameters (eq. def-phi)."""
        return _thermo_row(self._reduce()[0], self._order_parameters()[0], self._params[0], self._n, self.time,
                           self._step)

    def order_parameter(self, axis: str = "x") -> float:
        """Phi (eq. def-phi) with strips of width sigma parallel to ``axis`` ("x": lanes; "y": jammed)."""
        if axis not in ("x", "y"):
            raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
        return float(self._order_parameters()[0, 0 if axis == "x" else 1])

    # ------------------------------------------------------------------ exact state
    def state_dict(self) -> dict:
        """Everything needed to continue bit for bit: internal (x_n, v_{n-1/2}), images, species,
        step, params, seeds, precision, skin.  The neighbour list is not stored: a restored
        simulation rebuilds it before its first step, which leaves the trajectory unchanged bit for
        bit (rows are sorted, so the forces do not depend on when the list was built), and keeps
        checkpoints small (the list is ~20x the size of the positions)."""
        nl = self._nlist
        return {
            "format": STATE_FORMAT,
            "params": [p.to_dict() for p in self._params],
            "seeds": list(self._seeds),
            "precision": self._precision,
            "skin": nl.skin,
            "graph_block": self._graph_block,
            "step": self._step,
            "x": self._x[self._parity].numpy().copy(),
            "vh": self._vh.numpy().copy(),
            "image": self._image.numpy().copy(),
            "species": self._species.numpy().copy(),
        }

    @classmethod
    def from_state_dict(cls, state: dict, device: str = "cpu") -> "Simulation":
        """Rebuild a simulation from :meth:`state_dict` (exact continuation on the same device)."""
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a warplane state (format {state.get('format')!r}, expected {STATE_FORMAT!r})")
        self = cls.__new__(cls)
        params = [Params.from_dict(d) for d in state["params"]]
        self._setup(params, state["seeds"], device, state["precision"], float(state["skin"]),
                    int(state["graph_block"]))
        self._restore_arrays(state)
        return self

    def _restore_arrays(self, state: dict) -> None:
        nl = self._nlist
        npd = _np_dtype(self._k.dtype)
        if state["x"].shape[0] != self._N:
            raise ValueError("state arrays do not match the parameters' particle number")
        self._parity = 0
        self._x[0].assign(np.asarray(state["x"], dtype=npd))
        self._vh.assign(np.asarray(state["vh"], dtype=npd))
        self._image.assign(np.asarray(state["image"], dtype=np.int32))
        self._species.assign(np.asarray(state["species"], dtype=np.int8))
        if "nbr" in state:       # checkpoints written before 2026-12-13 hold the list: use it as it was
            if state["nbr"].shape[0] != nl.capacity:
                nl.capacity = int(state["nbr"].shape[0])
                nl.nbr = wp.zeros((nl.capacity, self._N), dtype=int, device=self._device)
            nl.nbr.assign(np.asarray(state["nbr"], dtype=np.int32))
            nl.count.assign(np.asarray(state["nbr_count"], dtype=np.int32))
            nl.x_build.assign(np.asarray(state["x_build"], dtype=npd))
            self._rebuild.assign(np.array([state["rebuild"]], dtype=np.int32))
        else:
            self._rebuild.fill_(1)
        self._status.zero_()
        self._step = int(state["step"])
        self._graphs.clear()


def _np_dtype(dtype):
    return np.float64 if dtype == wp.float64 else np.float32


def _thermo_row(red, phi: np.ndarray, p: Params, n: int, time: float, step: int) -> dict:
    """One replica's thermo() row from its THERMO_SUMS record ``red`` and order parameters ``phi``."""
    kx = 0.5 * p.mass * red["sum_u2"]
    ky = 0.5 * p.mass * red["sum_v2"]
    return {
        "step": step,
        "time": time,
        "kinetic_energy": kx + ky,
        "kinetic_energy_x": kx,
        "kinetic_energy_y": ky,
        "potential_energy": red["pair_energy"],
        "total_energy": kx + ky + red["pair_energy"],
        "drift_velocity": red["sum_su"] / n,
        "mean_u": red["sum_u"] / n,
        "mean_v": red["sum_v"] / n,
        "order_parameter": phi[0],
        "order_parameter_y": phi[1],
    }
