r"""Energy balance of one sweep point over its averaging window (paper's Discussion, eq. ene).

From the series a sweep records (the columns of ``Simulation.thermo()``: ``time``,
``kinetic_energy_x``, ``kinetic_energy_y``, ``drift_velocity``, ``total_energy``), the window means

    W'    = N a_x V0 u_d                  (work of the drive)
    Q'_hk = N a_x u_d^2                   (housekeeping heat)
    Q'_ex = Q'_ex,x + Q'_ex,y,  Q'_ex,x = a_x sum_i (delta u_i)^2 = a_x (2 K_x / m - N u_d^2),
                                Q'_ex,y = a_y sum_i v_i^2      = a_y 2 K_y / m

(:mod:`warplane.analysis.energy` derives them), per particle (divided by N, so points of different
L compare), and the energy drift [E(t_end) - E(t_min)] / (N (t_end - t_min)), which in a steady
state is ~0 and equals <W' - Q'> up to the sampling error of the window means.  No thermo column
beyond today's ``THERMO_COLUMNS`` is needed: sum u^2, sum v^2 and sum s u give all the terms.

Point files written before the energy balance was stored still hold what it follows from: the window
means T_x = <K_x / N - m u_d^2 / 2> and T_y = <K_y / N> (``temperature_x``, ``temperature_y``) and the
mean and standard deviation of u_d over the same samples, so that <Q'_ex,x> / N = 2 a_x T_x / m,
<Q'_ex,y> / N = 2 a_y T_y / m and <u_d^2> = <u_d>^2 + std(u_d)^2 (:func:`energy_balance_from_means`).
"""

from __future__ import annotations

import math

import numpy as np

from .energy import energy_balance

__all__ = ["point_energy_balance", "energy_balance_from_means", "stored_energy_balance", "ENERGY_FIELDS"]

#: The keys of :func:`point_energy_balance` (the fields a sweep point file gets).
ENERGY_FIELDS = ("work_rate", "housekeeping_rate", "excess_rate", "excess_rate_x", "excess_rate_y",
                 "excess_share_y", "energy_drift")


def point_energy_balance(series, params, t_min: float, t_max: float | None = None) -> dict:
    """Window means of the terms of eq. (ene), per particle, from a sweep point's recorded series.

    Parameters
    ----------
    series : Mapping or Recorder
        ``time``, ``kinetic_energy_x``, ``kinetic_energy_y``, ``drift_velocity`` and
        ``total_energy`` (or ``potential_energy``; without either, ``energy_drift`` is None), one
        entry per recorded row (as :func:`warplane.sweep.load_series` returns them), times strictly
        increasing.
    params : Params
        The point's parameters (``V0``, ``ax``, ``friction_ratio``, ``mass``, ``N``).
    t_min : float
        Start of the window, in sqrt(m sigma^2 / epsilon) (a point file's ``average_from``).
    t_max : float or None, default None
        End of the window; None: the end of the record.

    Returns
    -------
    dict
        Plain floats, rates per particle in epsilon per unit time:

        - ``work_rate``: <W'> / N = a_x V0 <u_d>
        - ``housekeeping_rate``: <Q'_hk> / N = a_x <u_d^2>
        - ``excess_rate``, ``excess_rate_x``, ``excess_rate_y``: <Q'_ex> / N and its x and y parts
        - ``excess_share_y``: <Q'_ex,y> / <Q'_ex> (None when Q'_ex = 0, a static box)
        - ``energy_drift``: [E(t_last) - E(t_first)] / (N (t_last - t_first)) over the window's samples
          (None with a single sample or without an energy series)
    """
    if not math.isfinite(float(t_min)):
        raise ValueError(f"t_min must be a finite time, got {t_min!r}")
    data = series.as_dict() if hasattr(series, "as_dict") else series
    has_energy = isinstance(data, dict) and ("total_energy" in data or "potential_energy" in data)
    if isinstance(data, dict) and not has_energy and "time" in data:
        data = {**data, "total_energy": np.zeros(np.shape(data["time"]))}      # rates only; no drift
    bal = energy_balance(data, params)
    m = bal.time >= float(t_min) - 1e-9
    if t_max is not None:
        m &= bal.time <= float(t_max) + 1e-9
    if not m.any():
        raise ValueError(f"no samples in the window t_min = {t_min} .. t_max = {t_max} "
                         f"(the record spans {bal.time[0]:g} .. {bal.time[-1]:g})")
    n = int(params.N)
    mean = {k: float(np.mean(getattr(bal, k)[m])) / n
            for k in ("work_rate", "housekeeping_rate", "excess_rate", "excess_rate_x", "excess_rate_y")}
    mean["excess_share_y"] = mean["excess_rate_y"] / mean["excess_rate"] if mean["excess_rate"] > 0 else None
    t, e = bal.time[m], bal.energy[m]
    mean["energy_drift"] = float((e[-1] - e[0]) / (n * (t[-1] - t[0]))) if len(t) > 1 and has_energy else None
    return mean


def energy_balance_from_means(params, drift_velocity: float, drift_velocity_std: float, temperature_x: float,
                              temperature_y: float) -> dict:
    """The window means of :func:`point_energy_balance` from a point file's stored window means, for
    point files written before the energy balance was stored (the module docstring: the same samples
    give the same values, to round-off; ``energy_drift`` is None, the energy series not being stored).

    Parameters
    ----------
    params : Params
        The point's parameters (``V0``, ``ax``, ``friction_ratio``, ``mass``).
    drift_velocity, drift_velocity_std : float
        Mean and (population) standard deviation of u_d over the window (``drift_velocity``,
        ``drift_velocity_std`` of a point file).
    temperature_x, temperature_y : float
        <K_x / N - m u_d^2 / 2> and <K_y / N> over the window (``temperature_x``, ``temperature_y``).

    Returns
    -------
    dict
        The keys of :data:`ENERGY_FIELDS`, per particle.
    """
    vals = {"drift_velocity": drift_velocity, "drift_velocity_std": drift_velocity_std,
            "temperature_x": temperature_x, "temperature_y": temperature_y}
    for name, v in vals.items():
        if v is None or isinstance(v, bool) or not math.isfinite(float(v)):
            raise ValueError(f"{name} must be a finite number, got {v!r}")
    if float(drift_velocity_std) < 0.0:
        raise ValueError(f"drift_velocity_std must be >= 0, got {drift_velocity_std!r}")
    ax, m = float(params.ax), float(params.mass)
    ay = float(params.ay)
    ud, sd = float(drift_velocity), float(drift_velocity_std)
    out = {"work_rate": ax * float(params.V0) * ud, "housekeeping_rate": ax * (ud * ud + sd * sd),
           "excess_rate_x": 2.0 * ax * float(temperature_x) / m, "excess_rate_y": 2.0 * ay * float(temperature_y) / m}
    out["excess_rate"] = out["excess_rate_x"] + out["excess_rate_y"]
    out["excess_share_y"] = out["excess_rate_y"] / out["excess_rate"] if out["excess_rate"] > 0 else None
    out["energy_drift"] = None
    return {k: out[k] for k in ENERGY_FIELDS}


#: What :func:`stored_energy_balance` derives the balance from in a point file without it.
_MEANS = ("drift_velocity", "drift_velocity_std", "temperature_x", "temperature_y")


def stored_energy_balance(point: dict) -> tuple[dict, bool]:
    """The energy balance of a sweep point file (a dict of :func:`warplane.sweep.load_results`): its
    stored fields, or, for a file written before they were stored, :func:`energy_balance_from_means` of
    its stored window means and ``params``.

    Parameters
    ----------
    point : dict
        A point file's scalars.

    Returns
    -------
    (dict, bool)
        The keys of :data:`ENERGY_FIELDS`, and whether they were derived.

    Raises
    ------
    ValueError
        When the file has neither the balance nor every one of ``params``, ``drift_velocity``,
        ``drift_velocity_std``, ``temperature_x``, ``temperature_y`` (a failure record, a very old file).
    """
    if point.get("work_rate") is not None:
        return {k: point.get(k) for k in ENERGY_FIELDS}, False
    missing = [k for k in ("params",) + _MEANS if point.get(k) is None]
    if missing:
        raise ValueError(f"point {point.get('key', '?')!r} has no energy balance and lacks {missing}")
    from ..params import Params

    return energy_balance_from_means(Params.from_dict(point["params"]), *(point[k] for k in _MEANS)), True
