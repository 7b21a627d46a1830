"""The engine: one batch of R replicas on a Warp device, composed of parts.

:class:`warplane.Simulation` (one system, scalar read-outs) and :class:`warplane.Ensemble`
(R systems, array read-outs) are two thin faces over an :class:`Engine`; neither subclasses the
other.  The engine owns, and does not inherit:

* a :class:`~warplane.device_state.DeviceState` (``engine.state``): the arrays, parity and step
  count, and the one place kernel arguments are built;
* a :class:`~warplane.plan.Plan` (``engine.plan``), chosen once from the size, the replicas and the
  device (:func:`warplane.plan.plan_for`) or given, and the stepper it names
  (:mod:`warplane.steppers`: host loop, captured graphs or replica blocks; one interface);
* a :class:`~warplane.sorting.ParticleOrder` (optional spatial sort) and the
  :class:`~warplane.readout.Readouts` (snapshots, thermo reductions, exact state);
* the run loop and its attached operations (:mod:`warplane.triggers`).

Errors: :mod:`warplane.errors`.  State between steps is (x_n, v_{n-1/2}) -- see
:mod:`warplane.kernels` for the update equations.
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from . import _warp
from .device_state import DeviceState, np_dtype
from .errors import MAX_STEP, ProtocolInterrupted, SimulationError  # noqa: F401 (re-exported)
from .limits import check_particle_arrays
from .params import Params
from .plan import GRAPH_BLOCK, STEP_PATHS, Plan, plan_for
from .readout import STATE_FORMAT, THERMO_SUMS, Readouts  # noqa: F401 (THERMO_SUMS: re-exported)
from .sorting import ParticleOrder
from .state import Snapshot, lattice_configuration
from .steppers import make_stepper
from .steppers.graphs import CHECK_EVERY
from .triggers import Periodic, Trigger
from .validation import require_int

__all__ = ["Engine", "SimulationError", "ProtocolInterrupted"]

#: Protocol steps between two polls of ``should_stop`` (on CUDA rounded to whole graph blocks, so
#: that the steps run exactly as in one call).
PROTOCOL_CHUNK = 200


def _stored_graph_block(state: dict) -> int | None:
    """The ``graph_block`` of a state dict: None (the defaults) where it is GRAPH_BLOCK, which every
    state written with the default holds (the trajectory does not depend on it: whole graph blocks
    and replica-block launches of any length give the same steps, bit for bit)."""
    gb = int(state["graph_block"])
    return None if gb == GRAPH_BLOCK else gb


@dataclass(eq=False)
class _Attached:
    operation: Callable
    trigger: Trigger
    active: bool = True


_COMMON = ("L", "density", "mass", "sigma", "epsilon", "dt", "potential", "kappa", "cutoff", "potential_params")
#: What a running system keeps: all but V0, a_x and a_y/a_x (switch_params, load_state).
_KEPT = _COMMON + ("init_steps",)


def _differing(a: Params, b: Params, keys: tuple) -> str | None:
    """The first of ``keys`` in which ``a`` and ``b`` differ, or None."""
    return next((key for key in keys if getattr(a, key) != getattr(b, key)), None)


def _resolve_plan(step_path, n: int, replicas: int, device: str, precision: str, builder: str,
                  graph_block: int | None) -> tuple[Plan, bool]:
    """(the plan, whether the user gave it) for ``step_path``: "auto", "graph", "blocks" or a Plan."""
    if isinstance(step_path, Plan):
        if step_path.path == "host" and device != "cpu":
            raise ValueError("a Plan with path 'host' runs on the CPU only; on CUDA use 'graph' or 'blocks'")
        if step_path.path == "graph" and device == "cpu":
            raise ValueError("a Plan with path 'graph' needs a CUDA device; the CPU steps on the host loop "
                             "(path 'host')")
        if step_path.path == "blocks" and builder != "cells":
            raise ValueError(f"a Plan with path 'blocks' needs neighbor_builder = 'cells' (the default), got {builder!r}")
        if step_path.path == "blocks" and device != "cpu" and step_path.block_dim == 0:
            raise ValueError("a Plan with path 'blocks' on CUDA needs block_dim (threads a block, a multiple of 32)")
        return step_path, True
    if not isinstance(step_path, str) or step_path not in STEP_PATHS:
        raise ValueError(f"step_path must be one of {STEP_PATHS} or a warplane.plan.Plan, got {step_path!r}")
    return plan_for(n, replicas, device, precision, step_path=step_path, builder=builder, graph_block=graph_block,
                    check_every=CHECK_EVERY), False


class Engine:
    """R replicas of the paper's model (eq. cov) in one set of device arrays and kernel launches.

    All replicas share N, L, mass, sigma, epsilon, dt and the potential; V0, a_x, friction_ratio and
    the seed may differ.  ``Engine(...)`` allocates the state (zero); :meth:`initial` runs the
    paper's initial protocol, :meth:`from_snapshots` / :meth:`from_state_dict` start from given states.
    Read-outs are per replica (arrays of length R, or an explicit replica index).  ``step_path`` is
    "auto" (the plan of :func:`warplane.plan.plan_for`), "graph", "blocks" or a
    :class:`warplane.plan.Plan`.
    """

    def __init__(self, params_list: Sequence[Params], seeds: Sequence[int], device: str = "cpu",
                 precision: str | None = None, skin: float = 0.4, graph_block: int | None = None,
                 neighbor_builder: str | None = None, sort_every: int | None = None, step_path="auto"):
        if not params_list:
            raise ValueError("at least one parameter set is needed")
        for p in params_list:
            if not isinstance(p, Params):
                raise ValueError(f"params must be a warplane.Params, got {type(p).__name__}")
        p0 = params_list[0]
        for p in params_list[1:]:
            if (key := _differing(p, p0, _COMMON)) is not None:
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
        device = _warp.resolve_device(device)
        precision, dtype = _warp.resolve_precision(precision, device)
        self.state = s = DeviceState(params_list, seeds, device, precision, dtype, skin, neighbor_builder)
        self.plan, explicit = _resolve_plan(step_path, s.n, s.R, device, precision, s.nlist.builder, graph_block)
        self._stepper = make_stepper(self.plan, s, explicit)
        # spatial sorting (sorting.py): the plan's period unless given; it changes no trajectory
        self._order = ParticleOrder(s, self.plan.sort_every if sort_every is None else sort_every,
                                    self.plan.graph_block)
        self._readouts = Readouts(s, self._order, self.plan.graph_block)
        self._attached: list[_Attached] = []

    @classmethod
    def initial(cls, params_list: Sequence[Params], seeds: Sequence[int],
                should_stop: Callable[[], bool] | None = None, **kwargs) -> "Engine":
        """The paper's initial protocol for every replica: random species on square-lattice sites,
        speed v_init in random directions, ``init_steps`` steps with a_x = a_y = V0 = 0.  Time and
        step count start at 0 after it.  ``should_stop`` is polled between chunks of
        ``PROTOCOL_CHUNK`` protocol steps; True raises :class:`ProtocolInterrupted`."""
        self = cls(params_list, seeds, **kwargs)
        s = self.state
        snaps = [lattice_configuration(p, np.random.default_rng(seed)) for p, seed in zip(s.params, s.seeds)]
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
        self.state.step = int(snapshots[0].step)
        return self

    @classmethod
    def from_state_dict(cls, state: dict, device: str = "cpu", step_path="auto",
                        sort_every: int | None = None) -> "Engine":
        """Rebuild an engine from :meth:`state_dict` (exact continuation on the same device, on any
        step path and with any ``sort_every``: they give the same trajectory; default None: the
        state's, else the plan's)."""
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a warplane state (format {state.get('format')!r}, expected {STATE_FORMAT!r})")
        params = [Params.from_dict(d) for d in state["params"]]
        self = cls(params, state["seeds"], device, state["precision"], float(state["skin"]),
                   _stored_graph_block(state), sort_every=state.get("sort_every") if sort_every is None else sort_every,
                   step_path=step_path)
        self._readouts.restore(state)
        self._stepper.invalidate()
        return self

    def load_state(self, state: dict) -> None:
        """Put a :meth:`state_dict` of this engine's shape (the same replicas, box, potential,
        precision; V0, a_x and a_y/a_x may differ) in place: the run continues from
        it bit for bit, and the attached operations stay attached (:meth:`from_state_dict` builds a
        new engine instead)."""
        s = self.state
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a warplane state (format {state.get('format')!r}, expected {STATE_FORMAT!r})")
        params = [Params.from_dict(d) for d in state["params"]]
        if len(params) != s.R:
            raise ValueError(f"the state holds {len(params)} replicas, this engine {s.R}")
        for old, new in zip(s.params, params):
            if (key := _differing(new, old, _KEPT)) is not None:
                raise ValueError(f"the state's '{key}' ({getattr(new, key)!r}) differs from this engine's "
                                 f"({getattr(old, key)!r}): use Engine.from_state_dict")
        if state.get("precision") != s.precision:
            raise ValueError(f"the state's precision ({state.get('precision')!r}) differs from this engine's "
                             f"({s.precision!r}): use Engine.from_state_dict")
        if float(state["skin"]) != s.nlist.skin:
            raise ValueError(f"the state's skin ({state['skin']!r}) differs from this engine's ({s.nlist.skin!r})")
        s.params = params
        s.seeds = [int(x) for x in state["seeds"]]
        s.set_param_arrays(params)
        self._readouts.restore(state)
        self._stepper.invalidate()

    def _load_snapshots(self, snaps: Sequence[Snapshot]) -> None:
        """Set x_n, v_n from host snapshots and derive v_{n-1/2} with the current parameters."""
        s = self.state
        p0 = s.params[0]
        xs, vs, ss, ims = [], [], [], []
        for r, snap in enumerate(snaps):
            if not isinstance(snap, Snapshot):
                raise ValueError(f"snapshot must be a warplane.Snapshot, got {type(snap).__name__}")
            if snap.N != s.n:
                raise ValueError(f"snapshot has N = {snap.N} particles but params give N = density * L^2 = {s.n}")
            if abs(snap.L - p0.L) > 1e-12 * p0.L:
                raise ValueError(f"snapshot box L = {snap.L:g} differs from params L = {p0.L:g}")
            if int(np.sum(snap.species == 1)) != s.n // 2:
                raise ValueError("snapshot 'species' must have exactly half the particles s=+1")
            x = np.mod(snap.positions, p0.L)
            x[x >= p0.L] = 0.0
            xs.append(x)
            vs.append(snap.velocities)
            ss.append(snap.species)
            ims.append(snap.images if snap.images is not None else np.zeros((s.n, 2), np.int32))
        npd = np_dtype(s.dtype)
        s.parity = 0
        s.x[0].assign(np.concatenate(xs).astype(npd))
        s.v.assign(np.concatenate(vs).astype(npd))
        s.species.assign(np.concatenate(ss).astype(np.int8))
        s.image.assign(np.concatenate(ims).astype(np.int32))
        self._order.reset()  # the snapshots are in the original order
        s.nlist.build(s.x[0], s.rebuild, s.status)
        s.derive_half_step()

    def _initial_protocol(self, should_stop: Callable[[], bool] | None = None) -> None:
        s = self.state
        steps = s.params[0].init_steps
        with warnings.catch_warnings():  # the parameters were validated (and warned about) already
            warnings.simplefilter("ignore")
            zero = [p.replace(V0=0.0, ax=0.0, friction_ratio=0.0) for p in s.params]
        s.set_param_arrays(zero)
        s.derive_half_step()
        if should_stop is None:
            self._advance(steps)
        else:
            # whole CUDA graph blocks per chunk: the blocks and the host-stepped rest run as in one call
            gb = self.plan.graph_block
            chunk = PROTOCOL_CHUNK if s.device == "cpu" else max(1, PROTOCOL_CHUNK // gb) * gb
            done = 0
            while done < steps:
                if done and should_stop():      # between chunks (a stop before the start is the caller's)
                    raise ProtocolInterrupted(done, steps)
                n = min(chunk, steps - done)
                self._advance(n)
                done += n
        self._switch_params(s.params)
        s.image.zero_()
        s.step = 0

    def switch_params(self, params_list: Sequence[Params]) -> None:
        """Change V0, a_x and a_y/a_x of the running replicas in place, at the current step (x_n and
        v_n are kept; v_{n-1/2} is derived again with the new friction and drive, as after the
        initial protocol).  Every other parameter must stay as it is (``ValueError`` naming it)."""
        s = self.state
        params_list = list(params_list)
        if len(params_list) != s.R:
            raise ValueError(f"params must have one entry per replica ({s.R}), got {len(params_list)}")
        for old, new in zip(s.params, params_list):
            if not isinstance(new, Params):
                raise ValueError(f"params must be a warplane.Params, got {type(new).__name__}")
            if (key := _differing(new, old, _KEPT)) is not None:
                raise ValueError(f"only V0, ax and friction_ratio can change in a running system, not "
                                 f"'{key}' ({getattr(old, key)!r} -> {getattr(new, key)!r})")
        self._switch_params(params_list)
        s.params = params_list
        self._stepper.invalidate()  # captured graphs froze the old drive's move bound

    def _switch_params(self, params_list: Sequence[Params]) -> None:
        """Change the friction / drive keeping (x_n, v_n) fixed."""
        s = self.state
        s.finish()
        s.set_param_arrays(params_list)
        s.derive_half_step()

    # ------------------------------------------------------------------ stepping
    @property
    def stepper(self):
        """The stepper of :attr:`plan` (:mod:`warplane.steppers`)."""
        return self._stepper

    def _advance(self, steps: int) -> None:
        """Advance ``steps`` steps (no callbacks)."""
        if steps <= 0:
            return
        if self._order.sort_every:  # chunks between spatial sorts at multiples of sort_every (sorting.py)
            self._order.advance(steps, self._stepper.advance)
        else:
            self._stepper.advance(steps)

    # ------------------------------------------------------------------ the run loop
    def run(self, steps: int, subject=None, until: Callable[[], bool] | None = None) -> None:
        """Advance ``steps`` velocity-Verlet steps, firing the attached operations on their triggers
        (semantics: :mod:`warplane.triggers`).  Operations are called with ``subject`` (the face
        that owns this engine; default the engine).  ``until()``, if given, is polled after each
        event's operations before the end: True ends the run there (at that step)."""
        require_int("steps", steps, low=0)
        subject = self if subject is None else subject
        end = self.state.step + int(steps)
        while self.state.step < end:
            due = [(a, a.trigger.next_after(self.state.step)) for a in self._attached]
            nxt = min([end] + [n for _, n in due])
            self._advance(nxt - self.state.step)
            for a, n in due:
                if n == self.state.step and a.active:
                    try:
                        a.operation(subject)
                    except Exception as err:
                        err.add_note(f"raised by the operation {_name(a.operation)} attached to the run, "
                                     f"at step {self.state.step} (the run stopped there)")
                        raise
            if until is not None and self.state.step < end and until():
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
        self._attached.append(_Attached(operation, trigger.bind(self.state.params[0].dt)))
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
        return self.state.R

    @property
    def n(self) -> int:
        """Particles per replica."""
        return self.state.n

    @property
    def params(self) -> list[Params]:
        return list(self.state.params)

    @property
    def seeds(self) -> list[int]:
        return list(self.state.seeds)

    @property
    def device(self) -> str:
        return self.state.device

    @property
    def precision(self) -> str:
        return self.state.precision

    @property
    def step(self) -> int:
        return self.state.step

    @property
    def time(self) -> float:
        return self.state.time

    @property
    def skin(self) -> float:
        return self.state.nlist.skin

    @property
    def neighbor_list_builds(self) -> int:
        """Number of Verlet-list builds so far: the host-triggered ones (the rebuilds inside a CUDA graph
        block or a replica block are not counted)."""
        return self.state.nlist.builds

    @property
    def sort_every(self) -> int:
        """Steps between spatial sorts of the particles (0 = never; :mod:`warplane.sorting`)."""
        return self._order.sort_every

    @property
    def unsafe_blocks(self) -> int:
        """CUDA graph blocks redone with a rebuild test every step (a step longer than the unchecked
        steps allow; :mod:`warplane.steppers.graphs`); 0 on the other paths."""
        return self._stepper.unsafe_blocks

    def check_replica(self, replica) -> int:
        return self._readouts.check_replica(replica)

    def snapshot(self, replica: int) -> Snapshot:
        """Host copy of one replica's state (positions in [0, L), v_n at the current step)."""
        return self._readouts.snapshot(replica)

    def snapshots(self) -> list[Snapshot]:
        """Host copies of all replicas (one device-to-host copy of each array)."""
        return self._readouts.snapshots()

    def forces(self, replica: int) -> np.ndarray:
        """Conservative pair forces of one replica at the current positions, (n, 2) float64."""
        return self._readouts.forces(replica)

    def potential_energies(self) -> np.ndarray:
        """Per replica: total pair energy at the current positions, shape (R,)."""
        return self._readouts.potential_energies()

    def kinetic_energies(self) -> np.ndarray:
        """Per replica: sum_i m v_i^2 / 2 at the current step, shape (R,)."""
        return self._readouts.kinetic_energies()

    def order_parameters(self, axis: str = "x") -> np.ndarray:
        """Per replica: Phi (eq. def-phi) with strips parallel to ``axis``, shape (R,)."""
        return self._readouts.order_parameters(axis)

    def thermo(self) -> dict:
        """The named thermo columns, device-reduced (:meth:`warplane.readout.Readouts.thermo`)."""
        return self._readouts.thermo()

    def thermo_row(self, replica: int) -> dict:
        """One replica's :meth:`thermo` columns as scalars."""
        return self._readouts.thermo_row(replica)

    def state_dict(self, replica: int | None = None) -> dict:
        """Everything needed to continue bit for bit (:meth:`warplane.readout.Readouts.state_dict`)."""
        return self._readouts.state_dict(replica)


def _name(operation) -> str:
    return getattr(operation, "__qualname__", None) or type(operation).__name__
