"""The results of a sweep: a point's stored scalars (:func:`point_result`, :func:`failure_result`) and
the phase diagram over the stored points (:func:`aggregate_seeds`, :func:`write_phase_diagram`, paper
Fig. 4).

Phi (eq. def-phi, strips parallel to x), Phi_y and the drift velocity u_d are averaged over
t >= average_from and classified with :func:`warplane.analysis.classify_features`, over the state the
run ends in (:func:`warplane.analysis.steady_state_start`).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from typing import Any, Iterable, Mapping

import numpy as np

from .config import FAILED_PHASE, POINT_FORMAT, StatePoint


def _point_fields(point: StatePoint) -> dict:
    """The fields every point file starts with: format, key, the point's values, its seed(s), params."""
    p = point.params
    return {"format": POINT_FORMAT, "key": point.key, "V0": float(p.V0), "friction_ratio": float(p.friction_ratio),
            "ax": float(p.ax), "L": float(p.L), "N": int(p.N), "seed": int(point.seed), **point.seed_fields(),
            "params": p.to_dict()}


def point_result(point: StatePoint, series: dict[str, np.ndarray], average_from: float, correlation=None,
                 coherence=None, demixing=None) -> dict:
    """The stored scalars of one point: time averages over t >= average_from of Phi, Phi_y, u_d and the
    phase label of :func:`warplane.analysis.classify_features` (eq. def-phi; u_d = (1/N) sum s_i u_i).
    ``correlation``: a :class:`~warplane.analysis.VelocityCorrelation` of frames in the window (eq.
    correlation); its first zeros are stored and C_yy(x, 0)'s enters the classification.  A run whose
    flow stopped for good inside the window (``flow_stopped_at``) is labelled by the part after the
    stop, the state it ends in (:func:`warplane.analysis.steady_state_start`); the averages stay over
    the whole window.  A point of ``seed_mode = "per_point"`` records ``seed_mode`` and
    ``derived_seed`` (the seed of its initial protocol) after ``seed``.  The energy balance of the
    window (:func:`warplane.analysis.point_energy_balance`: ``work_rate``, ``housekeeping_rate``,
    ``excess_rate`` and its ``_x``/``_y`` parts, ``excess_share_y``, ``energy_drift``, per particle) is
    stored where the series has the kinetic energies; the transverse coherence
    (:class:`warplane.analysis.TransverseCoherence`, ``transverse_coherence*``) where ``coherence``
    has frames; the species' first-shell demixing (:class:`warplane.analysis.SpeciesDemixing`,
    ``species_demixing*``) where ``demixing`` is given, with ``phase_demixing``, the label split by psi
    (:func:`warplane.analysis.demixing_phase`: a disordered flow with psi < ``GAS_DEMIXING_MAX`` is
    "gas"; ``phase`` itself is unchanged).

    Parameters
    ----------
    point : StatePoint
        The state point (its Params give dt and V0 for the window and the classification).
    series : dict of numpy.ndarray
        The point's recorded series (``step``, ``time``, ``order_parameter``, ``order_parameter_y``,
        ``drift_velocity``, ...; as :func:`load_series` returns them).
    average_from : float
        Start of the time averages, in sqrt(m sigma^2 / epsilon); the window begins at the first
        sample step at or after it.
    correlation : VelocityCorrelation or None, default None
        C_yy of frames in the window; None (or one without frames): no ``cyy_*`` entries.
    coherence : TransverseCoherence or None, default None
        The transverse coherence of the same frames; None (or one without frames): no
        ``transverse_coherence*`` entries.
    demixing : SpeciesDemixing or None, default None
        psi of frames in the window (``[run] demixing_every``); None: no ``species_demixing*`` entries
        (with no frame: they are None, frames 0).

    Returns
    -------
    dict
        The point file's scalars (JSON-serialisable).
    """
    from ..analysis import classify_features, demixing_phase, phase_features, point_energy_balance
    from ..analysis.phases import steady_state_window

    p = point.params
    start = math.ceil(average_from / p.dt - 1e-9)       # the first sample step of the window
    t_min = start * p.dt                                 # = that sample's time, bit for bit
    w = series["step"] >= start
    f = phase_features(series, p, t_min=t_min)
    cyy = {}
    if correlation is not None and correlation.n_frames:
        xc, yc, cell = correlation.zero_crossings(still=0.0)
        f = dataclasses.replace(f, correlation_x=xc, correlation_cell=cell)
        cyy = {"cyy_first_zero_x": None if math.isnan(xc) else xc, "cyy_first_zero_y": None if math.isnan(yc) else yc,
               "cyy_cell": cell, "cyy_frames": int(correlation.n_frames)}
    begin, stop = steady_state_window(series["time"], series["drift_velocity"], float(p.V0), t_min)
    label = f if begin == t_min else phase_features(series, p, t_min=begin)
    ud = series["drift_velocity"][w]
    extra = {}
    if "kinetic_energy_x" in series and "kinetic_energy_y" in series:
        extra.update(point_energy_balance(series, p, t_min))
    if coherence is not None and coherence.n_frames:
        extra.update(coherence.as_fields())
    phase = classify_features(label)
    if demixing is not None:
        extra.update(demixing.as_fields())
        extra["phase_demixing"] = demixing_phase(phase, label.phi, label.phi_std, extra["species_demixing"])
    return {**_point_fields(point),
            "steps": int(series["step"][-1]), "t_end": float(series["time"][-1]), "average_from": float(t_min),
            "samples_averaged": int(w.sum()),
            "order_parameter": f.phi, "order_parameter_std": f.phi_std, "order_parameter_y": f.phi_y,
            "drift_velocity": float(ud.mean()), "drift_velocity_std": float(ud.std()),
            "flow": None if math.isnan(f.flow) else f.flow,
            "temperature_x": f.temperature_x, "temperature_y": f.temperature_y, **cyy,
            "flow_stopped_at": None if math.isnan(stop) else stop,
            "phase": phase, **extra}


def failure_result(point: StatePoint, error: BaseException, settings: Mapping[str, Any] | None = None) -> dict:
    """The point file of a point whose simulation failed (a :class:`~warplane.SimulationError`):
    ``phase`` = ``"failed"``, ``error`` (the message) and ``error_step`` (the step it was detected at),
    no averages and no series file.  A sweep counts it as done (it is not computed again);
    :func:`load_results` leaves it out unless asked (``failed=True``)."""
    settings = dict(settings or {})
    step = getattr(error, "step", None)
    return {**_point_fields(point),
            "steps": int(settings["steps"]) if "steps" in settings else None, "phase": FAILED_PHASE,
            "error": str(error), "error_step": None if step is None else int(step),
            "device": settings.get("device")}


def aggregate_seeds(results: Iterable[dict]) -> list[dict]:
    """One row per (V0, friction_ratio, ax, L): Phi, Phi_y, u_d averaged over the seeds; ``phase`` is
    the label most of the seeds got (ties: the first in warplane.analysis.PHASES order), ``phases``
    all labels, ``n_seeds`` how many seeds were averaged."""
    from ..analysis import PHASES

    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["V0"], r["friction_ratio"], r["ax"], r["L"]), []).append(r)
    rows = []
    for (v, fr, ax, L), rs in groups.items():
        labels = [r["phase"] for r in rs]
        count = Counter(labels)
        top = max(count.values())
        phase = next(p for p in PHASES if count.get(p) == top) if set(labels) <= set(PHASES) else labels[0]
        rows.append({"V0": v, "friction_ratio": fr, "ax": ax, "L": L, "seed": ";".join(str(r["seed"]) for r in rs),
                     "n_seeds": len(rs),
                     "order_parameter": float(np.mean([r["order_parameter"] for r in rs])),
                     "order_parameter_y": float(np.mean([r["order_parameter_y"] for r in rs])),
                     "drift_velocity": float(np.mean([r["drift_velocity"] for r in rs])),
                     "phase": phase, "phases": ";".join(labels)})
    return rows


def point_phase(result: Mapping[str, Any]) -> str:
    """The label of a stored point with the gas-like criterion (a disordered flow with psi <
    :data:`~warplane.analysis.GAS_DEMIXING_MAX` is "gas"): the point file's ``phase_demixing`` where it
    has one (:func:`point_result` split the label by psi with the Phi of the label's own window), else
    :func:`warplane.analysis.demixing_phase` of its stored ``phase``, window Phi and psi; a point
    without psi (older point files) keeps its ``phase``.

    Parameters
    ----------
    result : Mapping
        A point file's contents (:func:`~warplane.sweep.load_results`).

    Returns
    -------
    str
    """
    from ..analysis import demixing_phase

    stored = result.get("phase_demixing")
    if stored is not None:
        return str(stored)
    return demixing_phase(result["phase"], result["order_parameter"], result.get("order_parameter_std", math.nan),
                          result.get("species_demixing"))


def figure_phase(phase: str) -> str:
    """The label of :func:`warplane.render.figure_phase_diagram`: 'no-flow', 'jammed' or 'flow'."""
    return phase if phase in ("no-flow", "jammed") else "flow"


CSV_COLUMNS = ("V0", "friction_ratio", "ax", "L", "seed", "n_seeds", "order_parameter", "order_parameter_y",
               "drift_velocity", "phase", "phases")
