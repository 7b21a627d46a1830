"""Particle flow and the classification of the paper's five dynamical phases (Fig. 4).

Phases (paper, section "Phase diagram"): "no-flow" (randomly mixed, almost the initial
configuration; V0 < 2), "jammed" (segregated, interfaces perpendicular to the drive, no current),
"lane" (Phi ~ 1, current), "gas" (uniform, gas-like, high temperature), "turbulence"
(turbulence-like convective flow, large-scale transverse velocity correlations; includes the
intermittent lane break-up of Fig. 5).  See :func:`classify_features` for the criteria.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ._common import check_snapshot
from .correlation import VelocityCorrelation
from .order import order_parameter, random_mixture_order_parameter

__all__ = ["drift_velocity", "particle_current", "species_mean_velocity", "PhaseFeatures", "phase_features",
           "classify_features", "classify_phase", "flow_stop_time", "steady_state_start",
           "PHASES", "FLOWING_PHASES"]

#: The phase labels of :func:`classify_phase`, in the order of the paper's Fig. 4 legend.
PHASES = ("no-flow", "jammed", "lane", "gas", "turbulence")
#: The labels of :data:`PHASES` whose runs flow at the end of their window ("no-flow" and "jammed" do not).
FLOWING_PHASES = tuple(p for p in PHASES if p not in ("no-flow", "jammed"))

#: |<u_d>| / V0 below this: no macroscopic current.  Static (no-flow, jammed) L = 80 runs measure
#: |<u_d>| / V0 <= 4e-5, flowing ones >= 0.05, hot boxes at V0 = 8-10, a_y/a_x <= 0.1 0.09-0.13
#: (docs/reproduction.md, the t = 10^4 diagram; 0.1 before, which cut through that last family).
FLOW_MIN = 0.01
#: Phi (or Phi_y) at or above this: segregated / laned (the paper's upper two Phi bins, 0.5-1).
PHI_ORDERED = 0.5
#: A no-flow state counts as segregated (jammed) when max(Phi, Phi_y) exceeds this multiple of the
#: random-mixture floor (when the floor is known), even below PHI_ORDERED.
JAM_FACTOR = 2.0
#: standard deviation of Phi(t) at or above this: lane order comes and goes (Fig. 5).
PHI_FLUCTUATION = 0.15
#: first zero of C_yy(x, 0) at or above this many coarse-graining cells: large-scale correlation.
CORRELATION_MIN_CELLS = 3.0


def drift_velocity(snapshot) -> float:
    """Drift velocity u_d = (1/N) sum_i s_i u_i (paper's Discussion, eq. (ene)).

    The mean speed along each species' drive.

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) in {+1, -1} and box
        side ``L`` (a :class:`warplane.Snapshot`).

    Returns
    -------
    float
        u_d, in sqrt(epsilon / m); 0.0 for a snapshot without particles.
    """
    _, v, s, _ = check_snapshot(snapshot)
    return float(np.mean(s * v[:, 0])) if len(s) else 0.0


def particle_current(snapshot) -> float:
    """Species current density along x, j = (1/L^2) sum_i s_i u_i = rho u_d.

    Particles per unit length and time crossing a line x = const, counted with the sign of their
    drive.

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) in {+1, -1} and box
        side ``L`` (a :class:`warplane.Snapshot`).

    Returns
    -------
    float
        j, in 1 / (sigma time) (time in sqrt(m sigma^2 / epsilon)).
    """
    _, v, s, L = check_snapshot(snapshot)
    return float(np.sum(s * v[:, 0]) / L ** 2)


def species_mean_velocity(snapshot) -> dict:
    """Mean velocity (u, v) of each species.

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) in {+1, -1} and box
        side ``L`` (a :class:`warplane.Snapshot`).

    Returns
    -------
    dict
        {+1: array (2,), -1: array (2,)}, in sqrt(epsilon / m); NaN for an absent species.
    """
    _, v, s, _ = check_snapshot(snapshot)
    return {k: (v[s == k].mean(axis=0) if np.any(s == k) else np.full(2, np.nan)) for k in (1, -1)}


@dataclass(frozen=True)
class PhaseFeatures:
    """Steady-state averages used by :func:`classify_features`.

    Built by :func:`phase_features`.

    Parameters
    ----------
    flow : float
        <u_d> / V0, dimensionless (NaN when V0 = 0).
    phi, phi_std : float
        Mean and standard deviation of Phi(t), strips parallel to x (eq. (def-phi)).
    phi_y : float
        Mean Phi with strips parallel to y.
    temperature_x : float
        (1/N) sum_i (m/2) (delta u_i)^2, delta u_i = u_i - s_i u_d, time-averaged, in epsilon.
    temperature_y : float
        (1/N) sum_i (m/2) v_i^2, time-averaged, in epsilon.
    correlation_x : float, default NaN
        First zero of C_yy(x, 0) (eq. (correlation)), in sigma; NaN if not measured or none
        within half the box.
    correlation_cell : float, default NaN
        The coarse-graining cell width of that C_yy, in sigma (NaN if not measured).
    phi_random : float, default NaN
        Phi of a random mixture with the run's particles per strip
        (:func:`~warplane.analysis.random_mixture_order_parameter`; NaN if unknown).
    """

    flow: float
    phi: float
    phi_std: float
    phi_y: float
    temperature_x: float
    temperature_y: float
    correlation_x: float = float("nan")
    correlation_cell: float = float("nan")
    phi_random: float = float("nan")

    def as_dict(self) -> dict:
        """The fields as a dict, name -> float."""
        return asdict(self)


def _series(source):
    data = source.as_dict() if hasattr(source, "as_dict") else source
    need = ("time", "drift_velocity", "order_parameter", "order_parameter_y", "kinetic_energy_x",
            "kinetic_energy_y")
    if not isinstance(data, dict) or any(k not in data for k in need):
        raise ValueError(f"source must be a Recorder or a mapping with the series {list(need)}")
    return {k: np.asarray(data[k], dtype=np.float64) for k in need}


def phase_features(source=None, params=None, snapshots=None, t_min: float | None = None,
                   cell_size: float = 2.0) -> PhaseFeatures:
    """Features of a run from recorded series and/or snapshots, averaged over t >= t_min.

    Parameters
    ----------
    source : Recorder, Mapping or None, default None
        A :class:`~warplane.analysis.Recorder` or a dict of recorded ``Simulation.thermo()`` series
        (``time``, ``drift_velocity``, ``order_parameter``, ``order_parameter_y``,
        ``kinetic_energy_x``, ``kinetic_energy_y``); None: computed from ``snapshots``.
    params : Params
        The run's parameters (reads ``V0``, ``mass``, ``N``, and ``L`` and ``sigma`` for
        ``phi_random``); required.
    snapshots : iterable of Snapshot or None, default None
        Snapshots of the run; those at t >= t_min give C_yy's first zero (eq. (correlation)), and
        all features come from them when ``source`` is None.
    t_min : float or None, default None
        Start of the steady-state window, in sqrt(m sigma^2 / epsilon); None: the middle of the
        record.  No sample at t >= t_min raises ``ValueError``.
    cell_size : float, default 2.0
        Coarse-graining cell of C_yy, in sigma, in (0, L].

    Returns
    -------
    PhaseFeatures
    """
    if params is None or not hasattr(params, "V0"):
        raise ValueError("params must be the run's warplane.Params (V0, mass, N)")
    V0, m = float(params.V0), float(getattr(params, "mass", 1.0))
    snaps = list(snapshots) if snapshots is not None else []
    if source is not None:
        d = _series(source)
    elif snaps:
        n = snaps[0].positions.shape[0]
        d = {"time": np.array([float(s.time) for s in snaps]),
             "drift_velocity": np.array([drift_velocity(s) for s in snaps]),
             "order_parameter": np.array([order_parameter(s, "x") for s in snaps]),
             "order_parameter_y": np.array([order_parameter(s, "y") for s in snaps]),
             "kinetic_energy_x": np.array([0.5 * m * np.sum(s.velocities[:, 0] ** 2) for s in snaps]),
             "kinetic_energy_y": np.array([0.5 * m * np.sum(s.velocities[:, 1] ** 2) for s in snaps])}
    else:
        raise ValueError("give a recorded series (source) or snapshots")
    t = d["time"]
    if t.size == 0:
        raise ValueError("the record is empty")
    if t_min is None:
        t_min = 0.5 * (t[0] + t[-1])
    w = t >= t_min
    if not w.any():
        raise ValueError(f"no samples at t >= t_min = {t_min} (record ends at {t[-1]})")
    n = int(params.N) if hasattr(params, "N") else snaps[0].positions.shape[0]
    ud = d["drift_velocity"][w]
    tx = (d["kinetic_energy_x"][w] - 0.5 * m * n * ud ** 2) / n
    ty = d["kinetic_energy_y"][w] / n
    xc, cell = float("nan"), float("nan")
    late = [s for s in snaps if float(s.time) >= t_min]
    if late:
        c = VelocityCorrelation(cell_size=cell_size)
        for s in late:
            c.accumulate(s)
        xc, _, cell = c.zero_crossings(still=0.0)
    phi = d["order_parameter"][w]
    phi_random = float("nan")
    if hasattr(params, "L") and hasattr(params, "sigma"):
        strips = max(1, int(round(float(params.L) / float(params.sigma))))
        per_strip = max(1, int(round(n / strips)))
        phi_random = random_mixture_order_parameter(per_strip)
    return PhaseFeatures(flow=float(np.mean(ud) / V0) if V0 > 0 else float("nan"),
                         phi=float(phi.mean()), phi_std=float(phi.std()),
                         phi_y=float(d["order_parameter_y"][w].mean()),
                         temperature_x=float(np.mean(tx)), temperature_y=float(np.mean(ty)),
                         correlation_x=xc, correlation_cell=cell, phi_random=phi_random)


def classify_features(f: PhaseFeatures) -> str:
    """The phase from steady-state features (thresholds are module constants).

    1. No current, ``|<u_d>| / V0 < FLOW_MIN`` = 0.01 (or V0 = 0) -- the paper: "when V0 is smaller than
       2.0 the external force is insufficient to produce any macroscale particle flow", the jammed
       state "without any motion nor transport of particles":

         * "jammed" if segregated, max(Phi, Phi_y) >= PHI_ORDERED = 0.5, or >= JAM_FACTOR = 2 times the
           random-mixture floor phi_random when that is known (at L = 80 the floor is 0.089 and
           jammed L = 80 boxes show Phi_y = 0.2-0.6 with a single perpendicular interface region;
           mixed no-flow boxes stay at the floor) (the paper's jammed state:
           particles segregate, interfaces perpendicular to the drive, so Phi_y is large while Phi
           is "exceptionally small"; a static segregated state of any orientation is counted here);
         * "no-flow" otherwise (randomly mixed; "Phi around 0.1" at L = 80, in general near the
           random-mixture floor :func:`~warplane.analysis.random_mixture_order_parameter`).
    2. Current:

         * "turbulence" if Phi(t) fluctuates, std >= PHI_FLUCTUATION = 0.15 (Fig. 5: lanes
           "break up stochastically" and re-form; spikes between Phi ~ 0 and ~ 1);
         * "lane" if Phi >= PHI_ORDERED = 0.5 (the upper two of the paper's Phi bins; Phi ~ 1 for
           the stable lanes at L = 80, lower in small boxes whose interfaces are a larger fraction);
         * otherwise disordered flow: "turbulence" if the transverse velocity is correlated on large
           scales -- the first zero of C_yy(x, 0) at >= CORRELATION_MIN_CELLS = 3 cells (the paper:
           x_c ~ 16 sigma, "correlation lengths that significantly exceed the particle size");
           without a C_yy measurement, if the transverse kinetic energy exceeds the longitudinal
           one, T_y >= T_x ("the energy is transmitted via the anisotropic dissipation from the x to
           the y direction").  Else "gas" (uniform gas-like mixture: hot, short-range correlated, the
           drive heating x more than y).

    Parameters
    ----------
    f : PhaseFeatures
        Steady-state features of the run (:func:`phase_features`).

    Returns
    -------
    str
        One of :data:`PHASES`.
    """
    if not isinstance(f, PhaseFeatures):
        raise ValueError(f"features must be a PhaseFeatures, got {type(f).__name__}")
    if not (f.flow >= FLOW_MIN):          # NaN (V0 = 0) counts as no current
        threshold = PHI_ORDERED
        if math.isfinite(f.phi_random):
            threshold = min(PHI_ORDERED, JAM_FACTOR * f.phi_random)
        return "jammed" if max(f.phi, f.phi_y) >= threshold else "no-flow"
    if f.phi_std >= PHI_FLUCTUATION:
        return "turbulence"
    if f.phi >= PHI_ORDERED:
        return "lane"
    if not math.isnan(f.correlation_x) or not math.isnan(f.correlation_cell):
        if not math.isnan(f.correlation_x) and f.correlation_x >= CORRELATION_MIN_CELLS * f.correlation_cell:
            return "turbulence"
        if math.isnan(f.correlation_x) and not math.isnan(f.correlation_cell):
            return "turbulence"       # C_yy(x, 0) stays positive over half the box
        return "gas"
    return "turbulence" if f.temperature_y >= f.temperature_x else "gas"


def flow_stop_time(time, drift_velocity, V0: float, window: float = 50.0) -> float:
    """When a flowing run stopped for good.

    The first time after which the mean of u_d / V0 over the preceding ``window`` time units stays
    below FLOW_MIN to the end of the record.  The start-up, the first ``window`` time units
    (particles accelerate from rest and collide), does not count as flow: only means over windows
    that begin after it do.

    Long runs at small a_y/a_x can flow for thousands of time units and then jam (docs/reproduction.md);
    their averages over a window that contains the stop mix the two states, and this time says so.

    Parameters
    ----------
    time : array_like
        Shape (n,). Sample times, in sqrt(m sigma^2 / epsilon), increasing.
    drift_velocity : array_like
        Shape (n,). u_d at those times, in sqrt(epsilon / m).
    V0 : float
        The drive speed of eq. (cov), in sqrt(epsilon / m).
    window : float, default 50.0
        Length of the running mean and of the start-up, in time units; > 0.

    Returns
    -------
    float
        The stop time; NaN when the run still flows at the end, or never flowed (no-flow from the
        start, V0 = 0, or an empty record).
    """
    t = np.asarray(time, dtype=np.float64)
    ud = np.asarray(drift_velocity, dtype=np.float64)
    if t.ndim != 1 or ud.shape != t.shape:
        raise ValueError(f"time and drift_velocity must be 1-d series of equal length, got shapes "
                         f"{t.shape} and {ud.shape}")
    if not (isinstance(window, (int, float)) and math.isfinite(window) and window > 0):
        raise ValueError(f"window must be a positive time, got {window!r}")
    if t.size == 0 or not V0 > 0:
        return float("nan")
    c = np.concatenate([[0.0], np.cumsum(ud / float(V0))])
    start = np.searchsorted(t, t - window, side="right")      # samples in (t - window, t]
    idx = np.arange(t.size)
    smooth = (c[idx + 1] - c[start]) / (idx + 1 - start)
    flowing = np.flatnonzero((smooth >= FLOW_MIN) & (t - window >= t[0] + window))
    if flowing.size == 0 or flowing[-1] == t.size - 1:
        return float("nan")
    return float(t[flowing[-1] + 1])


def steady_state_start(source, params, t_min: float | None = None) -> float:
    """Start of the state a recorded run ends in.

    t_min (default: the middle of the record), or the time its flow stopped for good
    (:func:`flow_stop_time`) when that is later -- a run that jams inside the averaging window ends
    in the jammed state.

    Parameters
    ----------
    source : Recorder or Mapping
        A :class:`~warplane.analysis.Recorder` or a dict of recorded ``Simulation.thermo()`` series
        (as for :func:`phase_features`).
    params : Params or None
        The run's parameters (reads ``V0``); None or V0 = 0: no stop time is looked for.
    t_min : float or None, default None
        Earliest start, in sqrt(m sigma^2 / epsilon); None: the middle of the record.

    Returns
    -------
    float
        The start time of the averaging window.
    """
    d = _series(source)
    t = d["time"]
    if t.size == 0:
        raise ValueError("the record is empty")
    if t_min is None:
        t_min = 0.5 * (t[0] + t[-1])
    if params is None or not hasattr(params, "V0"):
        return float(t_min)
    return steady_state_window(t, d["drift_velocity"], float(params.V0), float(t_min))[0]


def steady_state_window(time, drift_velocity, V0: float, t_min: float) -> tuple[float, float]:
    """(start, stop) of the state a recorded run ends in: ``stop`` = :func:`flow_stop_time` (NaN when
    the flow did not stop, or V0 <= 0), ``start`` = stop when that is later than ``t_min``, else
    t_min.  The one test of :func:`steady_state_start` and of the sweeps' point files
    (``flow_stopped_at``), which need both without computing the stop twice."""
    stop = flow_stop_time(time, drift_velocity, float(V0)) if V0 > 0 else float("nan")
    return (float(stop) if stop > t_min else float(t_min)), stop


def classify_phase(source=None, params=None, snapshots=None, t_min: float | None = None,
                   cell_size: float = 2.0) -> str:
    """The phase of a run (paper Fig. 4): one of :data:`PHASES`.

    :func:`phase_features` then :func:`classify_features`, over the state the run ends in (from
    :func:`steady_state_start` when a recorded series is given).

    Parameters
    ----------
    source : Recorder, Mapping or None, default None
        Recorded ``Simulation.thermo()`` series, as for :func:`phase_features`; None: use the
        snapshots.
    params : Params
        The run's parameters; required.
    snapshots : iterable of Snapshot or None, default None
        Snapshots of the run (C_yy's first zero; all features when ``source`` is None).
    t_min : float or None, default None
        Start of the steady-state window, in sqrt(m sigma^2 / epsilon); None: the middle of the
        record (later if the flow stopped, see :func:`steady_state_start`).
    cell_size : float, default 2.0
        Coarse-graining cell of C_yy, in sigma, in (0, L].

    Returns
    -------
    str
        "no-flow", "jammed", "lane", "gas" or "turbulence".
    """
    if source is not None:
        t_min = steady_state_start(source, params, t_min)
    return classify_features(phase_features(source, params, snapshots, t_min, cell_size))
