"""Observers during a run: device-reduced scalars every k steps, host accumulators every m steps.

The scalars come from ``Simulation.thermo()`` (on-device reductions: kinetic and potential energy,
drift velocity u_d, mean velocity, Phi of eq. def-phi for both strip orientations), so recording
them costs no full copy of the state to the host.  Accumulators (``Profiles``,
``VelocityCorrelation``, ``OrderParameter`` or anything with ``accumulate(snapshot)``) are fed with
``sim.snapshot()`` every ``snapshot_every`` steps.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["Recorder"]


def _every(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} must be a positive integer (steps), got {value!r}")
    return int(value)


class Recorder:
    """Record ``sim.thermo()`` scalars every ``every`` steps (and feed accumulators).

    Parameters
    ----------
    sim : a :class:`warplane.Simulation` (anything with ``thermo()``, ``snapshot()``, ``attach``)
    every : recording interval in steps
    quantities : names of ``thermo()`` entries to keep (default: all); ``time`` and ``step`` are
        always kept
    accumulators : objects with ``accumulate(snapshot)``, fed every ``snapshot_every`` steps
    snapshot_every : interval of the snapshot feed (default: ``every``)
    record_initial : record (and feed) the current state at construction, before the run
    replica : with an :class:`~warplane.Ensemble`, record (and feed) that replica alone, as scalars.
        Without it an Ensemble's rows hold every replica (arrays of length R); accumulators then
        need a replica (a snapshot is one system) and are refused without one.

    Results: ``time``, ``step``, ``recorder[name]`` (numpy arrays), ``as_dict()``, ``plot(name)``.
    """

    def __init__(self, sim, every: int = 100, quantities=None, accumulators=(), snapshot_every: int | None = None,
                 record_initial: bool = True, replica: int | None = None):
        self.sim = sim
        self.every = _every("every", every)
        self._engine, self.replica = None, replica
        if hasattr(sim, "engine"):     # a Simulation or Ensemble (Warp is loaded then)
            from ..face import one_replica
            from ..ensemble import Ensemble

            if replica is not None or (isinstance(sim, Ensemble) and accumulators):
                who = "Recorder" if replica is not None else "Recorder (accumulators take one system's snapshots)"
                self._engine, self.replica = one_replica(sim, replica, who)
        elif replica is not None:
            raise ValueError("Recorder 'replica' needs a warplane.Simulation or Ensemble")
        first = self._thermo(sim)
        allowed = [k for k in first if k not in ("time", "step")]
        if quantities is None:
            quantities = allowed
        elif isinstance(quantities, str):
            quantities = (quantities,)
        quantities = [q for q in quantities if q not in ("time", "step")]
        bad = [q for q in quantities if q not in allowed]
        if bad:
            raise ValueError(f"quantities {bad} are not recorded by thermo(); allowed: {allowed}")
        self.quantities = tuple(quantities)
        self.accumulators = tuple(accumulators)
        for a in self.accumulators:
            if not callable(getattr(a, "accumulate", None)):
                raise ValueError(f"accumulators must have an accumulate(snapshot) method, got {type(a).__name__}")
        self.snapshot_every = self.every if snapshot_every is None else _every("snapshot_every", snapshot_every)
        self._data = {k: [] for k in ("time", "step") + self.quantities}
        if record_initial:
            self._append(first)
            if self.accumulators:
                self._feed(sim)
        # keep the bound methods: Simulation.detach compares callbacks by identity
        self._record_cb, self._feed_cb = self._record, self._feed
        sim.attach(self._record_cb, every=self.every)
        if self.accumulators:
            sim.attach(self._feed_cb, every=self.snapshot_every)
        self._attached = True

    # ---- callbacks
    def _append(self, row: dict) -> None:
        for k in self._data:
            self._data[k].append(row[k])

    def _thermo(self, sim) -> dict:
        return sim.thermo() if self._engine is None else self._engine.thermo_row(self.replica)

    def _record(self, sim) -> None:
        self._append(self._thermo(sim))

    def _feed(self, sim) -> None:
        snap = sim.snapshot() if self._engine is None else self._engine.snapshot(self.replica)
        for a in self.accumulators:
            a.accumulate(snap)

    def detach(self) -> None:
        """Stop recording (the data stay)."""
        if self._attached:
            self.sim.detach(self._record_cb)
            if self.accumulators:
                self.sim.detach(self._feed_cb)
            self._attached = False

    def __repr__(self) -> str:
        t = self._data["time"]
        span = f" t={t[0]:g}..{t[-1]:g}" if t else ""
        acc = f" accumulators={len(self.accumulators)}" if self.accumulators else ""
        return (f"<Recorder every={self.every} rows={len(t)}{span} quantities={len(self.quantities)}{acc}"
                f"{'' if self._attached else ' detached'}>")

    # ---- results
    def __len__(self) -> int:
        return len(self._data["time"])

    def keys(self):
        """Names of the recorded columns: ``("time", "step", *quantities)``, in that order."""
        return tuple(self._data)

    def __contains__(self, name) -> bool:
        return name in self._data

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._data:
            raise KeyError(f"{name!r} is not recorded; recorded: {list(self._data)}")
        dtype = np.int64 if name == "step" else np.float64
        return np.asarray(self._data[name], dtype=dtype)

    @property
    def time(self) -> np.ndarray:
        """Simulated times of the recorded rows (float64, units sqrt(m sigma^2/epsilon))."""
        return self["time"]

    @property
    def step(self) -> np.ndarray:
        """Step counts of the recorded rows (int64)."""
        return self["step"]

    def as_dict(self) -> dict:
        """{name: numpy array} of everything recorded."""
        return {k: self[k] for k in self._data}

    def plot(self, name: str = "order_parameter", ax=None, **kw):
        """One recorded quantity against time (for Phi, eq. def-phi: the paper's Fig. 5 style).

        Parameters
        ----------
        name : str, optional
            A recorded column (see :meth:`keys`); default "order_parameter".  "order_parameter"
            and "order_parameter_y" are drawn by :func:`warplane.analysis.plot_order_parameter`.
            A name not recorded raises ``KeyError``.
        ax : matplotlib.axes.Axes, optional
            Axes to draw into; default None: a new figure (6 x 2.5 inches).
        **kw : Any
            Passed to ``ax.plot`` (or to ``plot_order_parameter``).

        Returns
        -------
        matplotlib.axes.Axes
        """
        if name in ("order_parameter", "order_parameter_y"):
            from .order import plot_order_parameter

            ax = plot_order_parameter(self.time, self[name], ax=ax, **kw)
            if name == "order_parameter_y":
                ax.set_ylabel(r"$\Phi_y$")
            return ax
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 2.5))
        ax.plot(self.time, self[name], **kw)
        ax.set_xlabel(r"$t$")
        ax.set_ylabel(name.replace("_", " "))
        return ax
