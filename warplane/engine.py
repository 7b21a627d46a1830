"""The engine: one batch of R replicas on a Warp device -- device arrays, neighbour list, step
loop, CUDA graph capture, named thermo reductions, the run loop with attached operations.

:class:`warplane.Simulation` (one system, scalar read-outs) and :class:`warplane.Ensemble`
(R systems, array read-outs) are two thin faces over an :class:`Engine`; neither subclasses the
other.  Particle i belongs to replica i // n; the per-replica parameters (V0, a_x, a_y) live in
device arrays that the kernels index, so every replica runs in the same launches and follows the
trajectory of its system run alone.

The engine's rooms: this module holds its core (the arrays, the constructors, the kernel launches,
the CPU step loop and the run loop); :mod:`warplane.graphs` the CUDA path (captured graph blocks);
:mod:`warplane.readout` the read-outs, thermo reductions and exact state; :mod:`warplane.face`
what the two faces share (:class:`Face`, :func:`one_replica`; importable from here too).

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
from .face import Face, one_replica
from .blocks import ReplicaBlocks, choose_step_path
from .graphs import CHECK_EVERY, MAX_MOVE, GraphBlocks
from .kernels import (ERR_NONFINITE, ST_CELL_OVERFLOW, ST_ERROR, ST_OVERFLOW, ST_SIZE, ST_UNSAFE, get_kernels,
                      pair_params)
from .limits import check_particle_arrays
from .neighbors import NeighborList
from .params import Params
from .sorting import ParticleOrder
from .readout import STATE_FORMAT, THERMO_SUMS, Readouts, _np_dtype  # noqa: F401 (THERMO_SUMS: re-exported)
from .state import Snapshot, lattice_configuration
from .triggers import Periodic, Trigger
from .validation import require_int

__all__ = ["Engine", "Face", "SimulationError", "ProtocolInterrupted", "one_replica"]

#: A particle that moves farther than MAX_STEP * sigma in one step stops the run (blow-up).
MAX_STEP = 0.25
#: Steps per captured CUDA graph by default (``graph_block`` of Engine, Simulation and Ensemble; the
#: replica-block path launches :func:`warplane.blocks.launch_steps` steps at a time unless graph_block is given).
GRAPH_BLOCK = 200


def _stored_graph_block(state: dict) -> int | None:
    """The ``graph_block`` of a state dict: None (the defaults) where it is GRAPH_BLOCK, which every
    state written with the default holds (the trajectory does not depend on it: whole graph blocks
    and replica-block launches of any length give the same steps, bit for bit)."""
    gb = int(state["graph_block"])
    return None if gb == GRAPH_BLOCK else gb
# CHECK_EVERY, MAX_MOVE (the CUDA graph blocks' rebuild test): warplane.graphs; STATE_FORMAT and
# THERMO_SUMS (the exact state, the thermo sums' record type): warplane.readout.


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
        The step that went bad; kept as the attribute ``step``.  On CUDA a graph block or a replica
        block that went bad is run again a step at a time from its start (the same trajectory), so
        this is the exact step there too, and the state left is that step's (since 2026-12-24).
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


class Engine(GraphBlocks, ReplicaBlocks, Readouts):
    """R replicas of the paper's model (eq. cov) in one set of device arrays and kernel launches.

    All replicas share N, L, mass, sigma, epsilon, dt and the potential; V0, a_x, friction_ratio and
    the seed may differ.  ``Engine(...)`` allocates the state (zero); :meth:`initial` runs the
    paper's initial protocol, :meth:`from_snapshots` / :meth:`from_state_dict` start from given states.
    Read-outs are per replica (arrays of length R, or an explicit replica index).  Two bases hold
    the rest of its code: :class:`warplane.graphs.GraphBlocks` (the CUDA graph blocks) and
    :class:`warplane.readout.Readouts` (read-outs, thermo reductions, exact state).
    """

    def __init__(self, params_list: Sequence[Params], seeds: Sequence[int], device: str = "cpu",
                 precision: str | None = None, skin: float = 0.4, graph_block: int | None = None,
                 neighbor_builder: str | None = None, sort_every: int = 0, step_path: str = "auto"):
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
            require_int("seed", s, low=0)
        if graph_block is not None:
            require_int("graph_block", graph_block, low=2)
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
        # (None: GRAPH_BLOCK steps a graph, and blocks.launch_steps() a replica-block launch)
        self._graph_block = -(-(graph_block or GRAPH_BLOCK) // CHECK_EVERY) * CHECK_EVERY
        self._launch_steps = None if graph_block is None else self._graph_block
        self.unsafe_blocks = 0  # CUDA blocks redone with a check every step (a step > max_move)
        self._unsafe_hold = 0   # graph blocks left to run with a test every step after an unsafe one
        self._step = 0
        self._attached: list[_Attached] = []
        k = self._k = get_kernels(dtype, p0.potential)
        self._pair = pair_params(k, p0)  # the potential's parameters, one struct for every pair kernel
        dev = self._device
        self._x = [wp.zeros(self._N, dtype=k.pos, device=dev) for _ in range(2)]
        self._parity = 0
        self._vh = wp.zeros(self._N, dtype=k.vec2, device=dev)
        self._v = wp.zeros(self._N, dtype=k.vec2, device=dev)
        self._f = wp.zeros(self._N, dtype=k.vec2, device=dev)
        self._e = wp.zeros(self._N, dtype=dtype, device=dev)
        self._image = wp.zeros(self._N, dtype=wp.vec2i, device=dev)
        self._f_acc = wp.zeros(self._N, dtype=k.vec2, device=dev)  # scatter buffer of pair_force_serial_from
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
        self._step_path = choose_step_path(step_path, dev, self._R, self._nlist.builder)
        self._rflag = None  # the replicas' own rebuild flags of the block path (blocks.py)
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
                   _stored_graph_block(state), sort_every=int(state.get("sort_every", 0)))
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
            xs.append(x)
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

    def switch_params(self, params_list: Sequence[Params]) -> None:
        """Change V0, a_x and a_y/a_x of the running replicas in place, at the current step (x_n and
        v_n are kept; v_{n-1/2} is derived again with the new friction and drive, as after the
        initial protocol).  Every other parameter must stay as it is (``ValueError`` naming it)."""
        params_list = list(params_list)
        if len(params_list) != self._R:
            raise ValueError(f"params must have one entry per replica ({self._R}), got {len(params_list)}")
        for old, new in zip(self._params, params_list):
            if not isinstance(new, Params):
                raise ValueError(f"params must be a warplane.Params, got {type(new).__name__}")
            for key in _COMMON + ("init_steps",):
                if getattr(new, key) != getattr(old, key):
                    raise ValueError(f"only V0, ax and friction_ratio can change in a running system, not "
                                     f"'{key}' ({getattr(old, key)!r} -> {getattr(new, key)!r})")
        self._switch_params(params_list)
        self._params = params_list
        self._graphs.clear()  # captured graphs froze the old drive's move bound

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
            max_move = self._max_move()
            trigger = 0.5 * nl.skin - (check_every - 1) * max_move
            if trigger <= 0.0:
                raise ValueError(f"skin {nl.skin:g} leaves no room for {check_every - 1} unchecked steps")
        inputs = self._pair_args(x_in, self._vh) + [
            d(p.dt), nl.x_build, d(trigger ** 2), d(max_move ** 2), d((MAX_STEP * p.sigma) ** 2),
            x_out, self._image, self._rebuild, self._status, self._f_acc]
        if self._serial_step:  # CPU: one thread runs the particles in index order, each pair evaluated once
            return wp.launch(self._k.step_serial, dim=1, inputs=inputs + [nl.first], device=self._device,
                             record_cmd=True)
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
        if self._step_path == "blocks":
            self._advance_blocks(steps)
        elif self._device == "cpu":
            self._advance_host(steps)
        else:
            self._advance_cuda(steps)

    def _advance_host(self, steps: int) -> None:
        cmds = self._cmds()
        rebuild = self._rebuild.numpy()
        status = self._status.numpy()
        for _ in range(steps):
            if rebuild[0]:
                self._grow_list(None, self._step, self._step,
                                lambda: self._nlist.build(self._x[self._parity], self._rebuild, self._status))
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

    def _save_chunk_start(self) -> tuple:
        """Copy the live state (x_n at the current parity, v_{n-1/2}, images) into the backup, before a
        CUDA chunk (a graph block or a replica-block launch) that may have to be redone; returns the
        live arrays for :meth:`_redo_chunk`."""
        if self._backup is None:
            self._backup = [wp.empty_like(a) for a in (self._x[0], self._vh, self._image)]
        live = (self._x[self._parity], self._vh, self._image)
        for dst, src in zip(self._backup, live):
            wp.copy(dst, src)
        return live

    def _redo_chunk(self, live: tuple, status) -> None:
        """Back to the chunk's saved start: clear the overflow, unsafe and error flags of ``status``
        (the host copy) on the device, restore ``live`` from the backup, request a rebuild."""
        status[ST_OVERFLOW] = status[ST_CELL_OVERFLOW] = status[ST_UNSAFE] = status[ST_ERROR] = 0
        self._status.assign(status)
        for dst, src in zip(live, self._backup):
            wp.copy(dst, src)
        self._rebuild.fill_(1)

    def _locate_error(self, live: tuple, status, n: int, replay) -> None:
        """A chunk of ``n`` steps from the current step went bad (``status``: its host copy): back to
        the chunk's saved start (``live``, :meth:`_save_chunk_start`) and through it again one step at
        a time with ``replay(n)`` (the same kernels, so the same trajectory bit for bit: it depends on
        neither the chunking nor the rebuild schedule), which stops at the exact step that goes bad and
        leaves that step's state, as the CPU's host loop does.  An error that does not recur is
        reported with the chunk's step range."""
        first, bits = self._step, int(status[ST_ERROR])
        self._redo_chunk(live, status)
        replay(n)
        self._raise_error(bits, first, first + n)

    def _grow_or_locate(self, live: tuple, status, n: int, replay) -> None:
        """Grow the arrays after an overflow in a chunk of ``n`` steps from the current step.  If the
        growth is refused (an array past the 2^31-byte limit), the chunk is run again a step at a time
        from its saved start (``replay(n)``, as in :meth:`_locate_error`), so that the error names the
        build that overflowed, at its exact step; the chunk's range otherwise."""
        try:
            self._grow_list(status, self._step, self._step + n if n > 1 else self._step)
        except SimulationError:
            if n == 1:
                raise
            self._redo_chunk(live, status)
            replay(n)
            raise

    @staticmethod
    def _when(first: int, last: int) -> str:
        """'at step N', or 'between steps A and B' for a chunk whose exact step is not known."""
        return f"at step {last}" if first == last else f"between steps {first} and {last}"

    def _raise_error(self, bits: int, first: int, last: int) -> None:
        when = self._when(first, last)
        t = last * self._params[0].dt
        if bits & ERR_NONFINITE:
            why = "a position or velocity became NaN/inf"
        else:
            why = f"a particle moved more than {MAX_STEP} sigma in one step (the integration blew up)"
        raise SimulationError(f"simulation went bad {when} (t = {t:g}): {why}. Hint: reduce dt "
                              f"(now {self._params[0].dt:g}) or check the initial state and parameters.", last)

    def _grow_list(self, status, first: int, last: int, build=None) -> None:
        """Grow the list and cell arrays after an overflow between steps ``first`` and ``last`` (or, with
        ``build``, call it: a host-side build that grows them itself); an array that would pass the
        2^31-byte limit stops the run with a SimulationError that says when."""
        try:
            self._nlist.grow(status) if build is None else build()
        except RuntimeError as err:
            raise SimulationError(f"simulation went bad {self._when(first, last)} (t = {last * self._params[0].dt:g}): "
                                  f"{err}", last) from err

    # ------------------------------------------------------------------ the run loop
    def run(self, steps: int, subject=None, until: Callable[[], bool] | None = None) -> None:
        """Advance ``steps`` velocity-Verlet steps, firing the attached operations on their triggers
        (semantics: :mod:`warplane.triggers`).  Operations are called with ``subject`` (the face
        that owns this engine; default the engine).  ``until()``, if given, is polled after each
        event's operations before the end: True ends the run there (at that step)."""
        require_int("steps", steps, low=0)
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
            require_int("every", every, low=1)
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
        """Number of Verlet-list builds so far: the host-triggered ones (the rebuilds inside a CUDA graph
        block or a replica block, warplane.blocks, are not counted)."""
        return self._nlist.builds

    @property
    def sort_every(self) -> int:
        """Steps between spatial sorts of the particles (0 = never; :mod:`warplane.sorting`)."""
        return self._order.sort_every

    def check_replica(self, replica) -> int:
        return require_int("replica", replica, low=0, high=self._R - 1)


def _name(operation) -> str:
    return getattr(operation, "__qualname__", None) or type(operation).__name__
