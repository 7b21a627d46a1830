"""The engine: one batch of R replicas on a Warp device -- device arrays, neighbour list, step
loop, CUDA graph capture, named thermo reductions, the run loop with attached operations.

:class:`warplane.Simulation` (one system, scalar read-outs) and :class:`warplane.Ensemble`
(R systems, array read-outs) are two thin faces over an :class:`Engine`; neither subclasses the
other.  Particle i belongs to replica i // n; the per-replica parameters (V0, a_x, a_y) live in
device arrays that the kernels index, so every replica runs in the same launches and follows the
trajectory of its system run alone.

State between steps is (x_n, v_{n-1/2}) -- see :mod:`warplane.kernels` for the update equations.
The run loop and its triggers: :mod:`warplane.triggers`.
"""

from __future__ import annotations

import numbers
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
from .sorting import ParticleOrder
from .state import Snapshot, lattice_configuration
from .triggers import Periodic, Trigger

__all__ = ["Engine", "Face", "SimulationError", "ProtocolInterrupted", "one_replica"]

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

    Raised by ``run`` (and the initial protocol) of :class:`~warplane.Simulation` and
    :class:`~warplane.Ensemble`; the state is left as it was at the step of detection.  Picklable,
    so that sweeps running points in worker processes can pass it back.

    Parameters
    ----------
    message : str
        What went wrong, with a hint (e.g. reduce dt); ``str(err)``.
    step : int
        The step at which it was detected (on CUDA: the end of the captured graph block, so the
        trouble began at most ``graph_block`` steps earlier); kept as the attribute ``step``.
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


@dataclass(eq=False)
class _Attached:
    operation: Callable
    trigger: Trigger
    active: bool = True


_COMMON = ("L", "density", "mass", "sigma", "epsilon", "dt", "potential", "kappa", "cutoff")
#: Record type of the per-replica thermo sums (:meth:`Engine._reduce`): one float64 field per
#: column of :data:`warplane.kernels.THERMO_COLUMNS` (sum_u2, sum_v2, sum_su, sum_u, sum_v, pair_energy).
THERMO_SUMS = np.dtype([(name, np.float64) for name in THERMO_COLUMNS])


class Engine:
    """R replicas of the paper's model (eq. cov) in one set of device arrays and kernel launches.

    All replicas share N, L, mass, sigma, epsilon, dt and the potential; V0, a_x, friction_ratio and
    the seed may differ.  ``Engine(...)`` allocates the state (zero); :meth:`initial` runs the
    paper's initial protocol, :meth:`from_snapshots` / :meth:`from_state_dict` start from given states.
    Read-outs are per replica (arrays of length R, or an explicit replica index).
    """

    def __init__(self, params_list: Sequence[Params], seeds: Sequence[int], device: str = "cpu",
                 precision: str | None = None, skin: float = 0.4, graph_block: int = 200,
                 neighbor_builder: str | None = None, sort_every: int = 0):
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
        if len(seeds) != len(params_list):
            raise ValueError(f"seeds must have one entry per replica ({len(params_list)}), got {len(seeds)}")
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
        self._order = ParticleOrder(self, sort_every)  # spatial sorting, tag <-> slot map (sorting.py)

    @classmethod
    def initial(cls, params_list: Sequence[Params], seeds: Sequence[int],
                should_stop: Callable[[], bool] | None = None, **kwargs) -> "Engine":
        """The paper's initial protocol for every replica: random species on square-lattice sites,
        speed v_init in random directions, ``init_steps`` steps with a_x = a_y = V0 = 0.  Time and
        step count start at 0 after it.  ``should_stop`` is polled between chunks of
        ``PROTOCOL_CHUNK`` protocol steps; True raises :class:`ProtocolInterrupted`."""
        self = cls(params_list, seeds, **kwargs)
        snaps = [lattice_configuration(p, np.random.default_rng(s)) for p, s in zip(self._params, self._seeds)]
        self._load_snapshots(snaps)
        self._initial_protocol(should_stop)
        return self

    @classmethod
    def from_snapshots(cls, params_list: Sequence[Params], snapshots: Sequence[Snapshot], seeds: Sequence[int],
                       **kwargs) -> "Engine":
        """Start from given states (no initial protocol); time and step are taken from the snapshots."""
        if len(snapshots) != len(params_list):
            raise ValueError("snapshots must have one entry per replica")
        steps = {int(s.step) for s in snapshots if isinstance(s, Snapshot)}
        if len(steps) > 1:
            raise ValueError("all snapshots of an ensemble must be at the same step")
        self = cls(params_list, seeds, **kwargs)
        self._load_snapshots(list(snapshots))
        self._step = int(snapshots[0].step)
        return self

    @classmethod
    def from_state_dict(cls, state: dict, device: str = "cpu") -> "Engine":
        """Rebuild an engine from :meth:`state_dict` (exact continuation on the same device)."""
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a warplane state (format {state.get('format')!r}, expected {STATE_FORMAT!r})")
        params = [Params.from_dict(d) for d in state["params"]]
        self = cls(params, state["seeds"], device, state["precision"], float(state["skin"]),
                   int(state["graph_block"]), sort_every=int(state.get("sort_every", 0)))
        self._restore_arrays(state)
        return self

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
        self._order.reset()  # the snapshots are in the original order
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
        if self._order.sort_every:  # chunks between spatial sorts at multiples of sort_every (sorting.py)
            self._order.advance(steps, self._advance_device)
        else:
            self._advance_device(steps)

    def _advance_device(self, steps: int) -> None:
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

    # ------------------------------------------------------------------ the run loop
    def run(self, steps: int, subject=None, until: Callable[[], bool] | None = None) -> None:
        """Advance ``steps`` velocity-Verlet steps, firing the attached operations on their triggers
        (semantics: :mod:`warplane.triggers`).  Operations are called with ``subject`` (the face
        that owns this engine; default the engine).  ``until()``, if given, is polled after each
        event's operations before the end: True ends the run there (at that step)."""
        if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 0:
            raise ValueError(f"steps must be a non-negative integer, got {steps!r}")
        subject = self if subject is None else subject
        end = self._step + int(steps)
        while self._step < end:
            due = [(a, a.trigger.next_after(self._step)) for a in self._attached]
            nxt = min([end] + [n for _, n in due])
            self._advance(nxt - self._step)
            for a, n in due:
                if n == self._step and a.active:
                    try:
                        a.operation(subject)
                    except Exception as err:
                        err.add_note(f"raised by the operation {_name(a.operation)} attached to the run, "
                                     f"at step {self._step} (the run stopped there)")
                        raise
            if until is not None and self._step < end and until():
                break

    def attach(self, operation: Callable, trigger: Trigger | None = None, every: int | None = None) -> Callable:
        """Fire ``operation(subject)`` on ``trigger`` during :meth:`run` (``every=k``, or an integer k
        as ``trigger``, is ``Periodic(k)``); returns ``operation`` (for :meth:`detach`)."""
        if not callable(operation):
            raise ValueError("callback must be callable")
        if isinstance(trigger, numbers.Integral) and not isinstance(trigger, bool) and every is None:
            trigger, every = None, trigger          # attach(callback, k): the signature before triggers
        if (trigger is None) == (every is None):
            raise ValueError("attach needs exactly one of trigger (a warplane.triggers.Trigger) and every (steps)")
        if every is not None:
            if isinstance(every, bool) or not isinstance(every, numbers.Integral) or every < 1:
                raise ValueError(f"every must be a positive integer, got {every!r}")
            trigger = Periodic(int(every))
        elif not isinstance(trigger, Trigger):
            raise ValueError(f"trigger must be a warplane.triggers.Trigger, got {type(trigger).__name__}")
        self._attached.append(_Attached(operation, trigger.bind(self._params[0].dt)))
        return operation

    def detach(self, operation: Callable) -> None:
        """Stop firing ``operation`` (every attachment of it), at once: also not later in the
        current step's events if a run is going on."""
        keep = []
        for a in self._attached:
            if a.operation == operation:
                a.active = False
            else:
                keep.append(a)
        self._attached = keep

    @property
    def attached(self) -> list[tuple[Callable, Trigger]]:
        """The attached (operation, trigger) pairs, in firing order."""
        return [(a.operation, a.trigger) for a in self._attached]

    # ------------------------------------------------------------------ read-out (per replica)
    @property
    def R(self) -> int:
        """Number of replicas."""
        return self._R

    @property
    def n(self) -> int:
        """Particles per replica."""
        return self._n

    @property
    def params(self) -> list[Params]:
        return list(self._params)

    @property
    def seeds(self) -> list[int]:
        return list(self._seeds)

    @property
    def device(self) -> str:
        return self._device

    @property
    def precision(self) -> str:
        return self._precision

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

    @property
    def sort_every(self) -> int:
        """Steps between spatial sorts of the particles (0 = never; :mod:`warplane.sorting`)."""
        return self._order.sort_every

    def check_replica(self, replica) -> int:
        if isinstance(replica, bool) or not isinstance(replica, numbers.Integral) or not 0 <= replica < self._R:
            raise ValueError(f"replica must be an integer in [0, {self._R - 1}], got {replica!r}")
        return int(replica)

    def _host_arrays(self):
        self._finish()
        x = self._order.to_original(self._x[self._parity].numpy()[:, :2].astype(np.float64))
        v = self._order.to_original(self._v.numpy().astype(np.float64))
        return x, v

    def _replica_snapshot(self, r: int, x, v) -> Snapshot:
        sl = slice(r * self._n, (r + 1) * self._n)
        un = self._order.to_original
        return Snapshot(x[sl], v[sl], un(self._species.numpy())[sl].copy(), self._params[r].L, self.time,
                        self._step, un(self._image.numpy())[sl].copy())

    def snapshot(self, replica: int) -> Snapshot:
        """Host copy of one replica's state (positions in [0, L), v_n at the current step)."""
        r = self.check_replica(replica)
        x, v = self._host_arrays()
        return self._replica_snapshot(r, x, v)

    def snapshots(self) -> list[Snapshot]:
        """Host copies of all replicas (one device-to-host copy)."""
        x, v = self._host_arrays()
        return [self._replica_snapshot(r, x, v) for r in range(self._R)]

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
        a spatial sort also ``tag``, the slot order to restore, :mod:`warplane.sorting`); of every replica, or of ``replica`` alone (a state of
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
            "x": un(self._x[self._parity].numpy())[sl].copy(),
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
        self._x[0].assign(np.asarray(a["x"], dtype=npd))
        self._vh.assign(np.asarray(a["vh"], dtype=npd))
        self._image.assign(np.asarray(a["image"], dtype=np.int32))
        self._species.assign(np.asarray(a["species"], dtype=np.int8))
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


class Face:
    """What :class:`~warplane.Simulation` and :class:`~warplane.Ensemble` share: a view of one
    :class:`Engine` (``self.engine``), its run loop, bookkeeping and exact state.  The read-outs
    (scalars for a Simulation, arrays for an Ensemble) are the faces' own, computed by the engine."""

    _engine: Engine

    @classmethod
    def _wrap(cls, engine: Engine):
        self = cls.__new__(cls)
        self._engine = engine
        return self

    @property
    def engine(self) -> Engine:
        """The replica-batch engine behind this face."""
        return self._engine

    # ---- the run loop
    def run(self, steps: int, until: Callable[[], bool] | None = None):
        """Advance ``steps`` velocity-Verlet steps of the equations of motion, eq. (cov).

        Attached operations (:meth:`attach`) fire on their triggers (semantics:
        :mod:`warplane.triggers`), called with this object.  A run that goes bad (non-finite
        values, a particle moving more than ``MAX_STEP`` sigma in one step) raises
        :class:`~warplane.SimulationError`.

        Parameters
        ----------
        steps : int
            Number of time steps dt to advance; a non-negative integer (0 does nothing), else
            ``ValueError``.  The time advances by ``steps * dt`` (units sqrt(m sigma^2/epsilon)).
        until : callable, optional
            ``until() -> bool``, polled after each event's operations before the end of the run;
            True ends the run there (at that step).  Default None: run all ``steps``.

        Returns
        -------
        Simulation or Ensemble
            ``self``, for chaining (``sim.run(1000).thermo()``).
        """
        self._engine.run(steps, self, until)
        return self

    def attach(self, operation: Callable, trigger: Trigger | None = None, every: int | None = None) -> Callable:
        """Call ``operation(self)`` on ``trigger`` during :meth:`run`.

        Exactly one of ``trigger`` and ``every`` is given (``attach(op, k)`` with an integer k is
        read as ``every=k``).  Operations fire in the order attached; an exception raised by one
        stops the run at that step (with a note naming the operation).

        Parameters
        ----------
        operation : callable
            ``operation(subject)``, called with this Simulation / Ensemble; must be callable,
            else ``ValueError``.
        trigger : warplane.triggers.Trigger or int, optional
            When to fire, e.g. ``Periodic(k)`` or ``EveryTime(dt)`` (see :mod:`warplane.triggers`);
            an integer k means ``Periodic(k)``.  Default None (then ``every`` is needed).
        every : int, optional
            Fire every ``every`` steps (at the steps that are multiples of it; never at the step a
            run starts from); a positive integer, else ``ValueError``.  Default None.

        Returns
        -------
        callable
            ``operation`` itself, to pass to :meth:`detach` later.
        """
        return self._engine.attach(operation, trigger, every)

    def detach(self, operation: Callable) -> None:
        """Stop firing ``operation`` (every attachment of it), at once.

        Also not later in the current step's events if a run is going on.  An operation that is
        not attached is ignored.

        Parameters
        ----------
        operation : callable
            What :meth:`attach` was given (compared by equality, so pass the same bound method).
        """
        self._engine.detach(operation)

    # ---- bookkeeping
    @property
    def device(self) -> str:
        """The Warp device the state lives on, as Warp names it ("cpu", "cuda:0", ...)."""
        return self._engine.device

    @property
    def precision(self) -> str:
        """The floating-point precision of the device arrays: "float64" or "float32"."""
        return self._engine.precision

    @property
    def N(self) -> int:
        """Particles per system."""
        return self._engine.n

    @property
    def step(self) -> int:
        """Steps run since the initial protocol ended (or the step of the snapshot / state started from)."""
        return self._engine.step

    @property
    def time(self) -> float:
        """Simulated time ``step * dt``, in units sqrt(m sigma^2/epsilon)."""
        return self._engine.time

    @property
    def skin(self) -> float:
        """Verlet-list skin in sigma (list radius = cut-off + skin)."""
        return self._engine.skin

    @property
    def sort_every(self) -> int:
        """Steps between spatial sorts of the particles, 0 = never (see :mod:`warplane.sorting`)."""
        return self._engine.sort_every

    @property
    def neighbor_list_builds(self) -> int:
        """Number of Verlet-list builds so far (host-triggered ones; CUDA graph rebuilds not counted)."""
        return self._engine.neighbor_list_builds

    @property
    def unsafe_blocks(self) -> int:
        """CUDA graph blocks redone with a rebuild test every step (a step longer than MAX_MOVE)."""
        return self._engine.unsafe_blocks

    # ---- exact state
    def state_dict(self) -> dict:
        """Everything needed to continue bit for bit (see :meth:`Engine.state_dict`)."""
        return self._engine.state_dict()

    @classmethod
    def from_state_dict(cls, state: dict, device: str = "cpu"):
        """Rebuild from :meth:`state_dict` (exact continuation on the same device).

        Parameters
        ----------
        state : dict
            A dict returned by ``state_dict()`` (format ``STATE_FORMAT``, "warplane-state-1"), e.g.
            from :func:`warplane.io.load_checkpoint`; another format raises ``ValueError``.  A
            :class:`~warplane.Simulation` needs a state of one replica.
        device : str, optional
            Warp device to restore onto, "cpu" (default) or "cuda", "cuda:0", ...; bit-for-bit
            continuation holds on the device (and precision) the state was saved from.

        Returns
        -------
        Simulation or Ensemble
            The restored object, at the saved step, with no operations attached.
        """
        return cls._wrap(cls._check_engine(Engine.from_state_dict(state, device=device)))

    @classmethod
    def _check_engine(cls, engine: Engine) -> Engine:
        return engine


def _np_dtype(dtype):
    return np.float64 if dtype == wp.float64 else np.float32


def _name(operation) -> str:
    return getattr(operation, "__qualname__", None) or type(operation).__name__


def one_replica(source, replica, who: str) -> tuple[Engine, int]:
    """``(engine, replica index)`` of what a writer of one system was given: a
    :class:`~warplane.Simulation` (replica None or 0), or an :class:`~warplane.Ensemble` with an
    explicit ``replica``.  An Ensemble without one is refused (a ValueError naming ``replica``)."""
    from .ensemble import Ensemble
    from .simulation import Simulation

    if isinstance(source, Simulation):
        if replica not in (None, 0):
            raise ValueError(f"{who}: replica = {replica!r} given with a Simulation (one system: replica 0)")
        return source.engine, 0
    if isinstance(source, Ensemble):
        if replica is None:
            raise ValueError(f"{who} was given an Ensemble of {source.R} replicas without a replica: pass "
                             f"replica=<index in [0, {source.R - 1}]> to choose the system it writes")
        return source.engine, source.engine.check_replica(replica)
    raise ValueError(f"{who} needs a warplane.Simulation or Ensemble, got {type(source).__name__}")
