r"""Energy balance of the driven mixture (paper's Discussion, eq. ene).

With E = sum_i [m v_i^2 / 2 + sum_{j>i} phi(r_ij)], eq. cov gives EXACTLY (the pair forces do
-dU/dt of work, so only friction and drive remain)

    dE/dt = sum_i [a_x s_i V0 u_i - a_x u_i^2 - a_y v_i^2].                                    (1)

Define u_d = (1/N) sum_i s_i u_i and delta u_i = u_i - s_i u_d.  Then, using s_i^2 = 1,

    sum_i s_i u_i        = N u_d                                  -> work  W' = N a_x V0 u_d
    sum_i s_i delta u_i  = N u_d - u_d sum_i s_i^2 = 0            (by the definition of u_d)
    sum_i u_i^2          = sum_i (delta u_i)^2 + 2 u_d sum_i s_i delta u_i + u_d^2 sum_i s_i^2
                         = sum_i (delta u_i)^2 + N u_d^2

so (1) becomes

    dE/dt = N a_x u_d (V0 - u_d) - sum_i [a_x (delta u_i)^2 + a_y v_i^2]                       (eq. ene)
          = W' - Q'_hk - Q'_ex,   Q'_hk = N a_x u_d^2,   Q'_ex = sum_i [a_x (delta u_i)^2 + a_y v_i^2].

What is dropped: nothing, as long as delta v_i is v_i itself (the paper's "delta v_i = v_i").  No
term with sum_i s_i appears (only s_i^2 = 1 is used).  The paper's identification delta v_i = v_i
rests on sum_i v_i = 0: the pair forces cancel (third law), so d(sum_i m v_i)/dt = -a_y sum_i v_i
and the mean transverse velocity vbar = (1/N) sum_i v_i decays to 0.  Read delta v_i as the
fluctuation v_i - vbar instead, and eq. ene misses the term -N a_y vbar^2 (``mean_flow_rate_y``
below).  Likewise sum_i s_i = 0 (half the particles of each sign) makes
d(sum_i m u_i)/dt = -a_x sum_i u_i, so sum_i delta u_i = N ubar decays to 0 and the delta u_i
are fluctuations of zero mean only in the steady state; eq. ene itself does not need it.

In a run, the velocity-Verlet scheme keeps E only up to O(dt^2) (leading term
(dt^2 / 8m) sum_i |F_i|^2, the difference between the energy and the scheme's shadow energy), and the
time integral of the rates between recorded frames spaced Delta apart carries the trapezoid error
<= (Delta^2 / 12) int |f''| dt (:meth:`EnergyBalance.quadrature_error_bound`).

All rates follow from the device-reduced scalars of ``Simulation.thermo()``:
sum_i (delta u_i)^2 = 2 K_x / m - N u_d^2 and sum_i v_i^2 = 2 K_y / m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..potentials import get_potential
from ._common import check_snapshot, pair_blocks

__all__ = ["EnergyBalance", "energy_balance", "energy_rates", "pair_potential_energy"]


def _friction(params):
    """(V0, a_x, a_y, m) from a Params-like object."""
    try:
        V0, ax = float(params.V0), float(params.ax)
        ay = float(params.ay) if hasattr(params, "ay") else float(params.friction_ratio) * ax
        m = float(getattr(params, "mass", 1.0))
    except (AttributeError, TypeError, ValueError):
        raise ValueError(f"params must be a warplane.Params (V0, ax, friction_ratio or ay, mass), "
                         f"got {type(params).__name__}") from None
    return V0, ax, ay, m


def pair_potential_energy(snapshot, params) -> float:
    """Potential energy U = sum_{i<j} phi(r_ij) of one snapshot (the potential part of E in eq. (ene)).

    Minimum-image distances; phi is the run's pair potential (eq. (wca), or the LJ or Yukawa option)
    cut and shifted at ``params.cutoff``, from :mod:`warplane.potentials`'s table (the definition the
    kernels' wp.func mirrors), in numpy.  Brute force in row blocks, O(N^2): meant for checks and
    small systems.

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions`` (N, 2) in sigma, ``velocities``, ``species`` and box side ``L``.
    params : Params
        The run's parameters; reads ``potential``, ``cutoff``, ``sigma``, ``epsilon`` and the
        potential's own fields (``kappa``).

    Returns
    -------
    float
        U, in epsilon.
    """
    x, _, _, L = check_snapshot(snapshot)
    try:
        pot = get_potential(params.potential)
        rc = float(params.cutoff)
        shift = pot.shift(params)  # reads sigma, epsilon and the potential's own parameters
    except AttributeError:
        raise ValueError("params must be a warplane.Params (potential, cutoff, sigma, epsilon and the "
                         "potential's own parameters)") from None
    total = 0.0
    for _, _, near, r2 in pair_blocks(x, L, rc):
        total += float(np.sum(pot.energy(np.sqrt(r2[near]), params) + shift))
    return total


def energy_rates(snapshot, params) -> dict:
    """Instantaneous terms of eq. (ene) from one snapshot's velocities (see the module docstring).

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions``, ``velocities`` (N, 2) in sqrt(epsilon / m), ``species``
        (N,) in {+1, -1} and box side ``L``.
    params : Params
        The run's parameters; reads ``V0``, ``ax``, ``ay`` (or ``friction_ratio``) and ``mass``
        (default 1 if absent).

    Returns
    -------
    dict
        Rates in epsilon per unit time (time in sqrt(m sigma^2 / epsilon)), velocities in
        sqrt(epsilon / m), energies in epsilon:

        - ``drift_velocity``: u_d = (1/N) sum_i s_i u_i
        - ``work_rate``: W' = N a_x V0 u_d
        - ``housekeeping_rate``: Q'_hk = N a_x u_d^2
        - ``excess_rate_x``: sum_i a_x (delta u_i)^2
        - ``excess_rate_y``: sum_i a_y v_i^2
        - ``excess_rate``: Q'_ex, the sum of the two
        - ``energy_rate``: the exact right-hand side (1), sum_i [a_x s_i V0 u_i - a_x u_i^2 - a_y v_i^2]
        - ``kinetic_energy``: sum_i m ``|v_i|^2`` / 2
        - ``mean_u``, ``mean_v``: (1/N) sum_i u_i and (1/N) sum_i v_i
        - ``mean_flow_rate_y``: N a_y vbar^2, the term eq. (ene) drops if delta v_i = v_i - vbar
    """
    _, v, s, _ = check_snapshot(snapshot)
    V0, ax, ay, m = _friction(params)
    n = len(v)
    s = s.astype(np.float64)
    u, w = v[:, 0], v[:, 1]
    ud = float(np.mean(s * u))
    du = u - s * ud
    out = {
        "drift_velocity": ud,
        "work_rate": n * ax * V0 * ud,
        "housekeeping_rate": n * ax * ud ** 2,
        "excess_rate_x": float(ax * np.sum(du ** 2)),
        "excess_rate_y": float(ay * np.sum(w ** 2)),
        "energy_rate": float(np.sum(ax * s * V0 * u - ax * u ** 2 - ay * w ** 2)),
        "kinetic_energy": float(0.5 * m * np.sum(v ** 2)),
        "mean_u": float(np.mean(u)),
        "mean_v": float(np.mean(w)),
    }
    out["excess_rate"] = out["excess_rate_x"] + out["excess_rate_y"]
    out["mean_flow_rate_y"] = n * ay * out["mean_v"] ** 2
    return out


@dataclass
class EnergyBalance:
    """Time series of the terms of eq. (ene), one entry per recorded frame.

    Built by :func:`energy_balance`.  All arrays are 1-D of equal length; rates are in epsilon per
    unit time (time in sqrt(m sigma^2 / epsilon)).

    Parameters
    ----------
    time : numpy.ndarray
        Times of the frames, in sqrt(m sigma^2 / epsilon), strictly increasing.
    energy : numpy.ndarray
        Total energy E = kinetic + potential, in epsilon.
    drift_velocity : numpy.ndarray
        u_d = (1/N) sum_i s_i u_i, in sqrt(epsilon / m).
    work_rate : numpy.ndarray
        W' = N a_x V0 u_d.
    housekeeping_rate : numpy.ndarray
        Q'_hk = N a_x u_d^2.
    excess_rate_x : numpy.ndarray
        sum_i a_x (delta u_i)^2, the x part of Q'_ex.
    excess_rate_y : numpy.ndarray
        sum_i a_y v_i^2, the y part of Q'_ex.
    """

    time: np.ndarray
    energy: np.ndarray
    drift_velocity: np.ndarray
    work_rate: np.ndarray
    housekeeping_rate: np.ndarray
    excess_rate_x: np.ndarray
    excess_rate_y: np.ndarray

    @property
    def excess_rate(self) -> np.ndarray:
        """Q'_ex = sum_i [a_x (delta u_i)^2 + a_y v_i^2]."""
        return self.excess_rate_x + self.excess_rate_y

    @property
    def heat_rate(self) -> np.ndarray:
        """Q' = Q'_hk + Q'_ex."""
        return self.housekeeping_rate + self.excess_rate

    @property
    def supply_rate(self) -> np.ndarray:
        """Right-hand side of eq. ene, W' - Q'_hk - Q'_ex."""
        return self.work_rate - self.heat_rate

    # ---- discrete balance between recorded frames
    def energy_change(self) -> np.ndarray:
        """E(t_{j+1}) - E(t_j), per interval."""
        return np.diff(self.energy)

    def supplied_energy(self) -> np.ndarray:
        """Trapezoid integral of W' - Q' over each interval."""
        f = self.supply_rate
        return 0.5 * np.diff(self.time) * (f[1:] + f[:-1])

    def energy_rate(self):
        """(t_mid, finite-difference dE/dt, interval mean of W' - Q' by the trapezoid rule)."""
        dt = np.diff(self.time)
        return 0.5 * (self.time[1:] + self.time[:-1]), self.energy_change() / dt, self.supplied_energy() / dt

    @property
    def residual(self) -> float:
        """[E(t_end) - E(t_0)] - int (W' - Q') dt over the whole record (0 for exact dynamics)."""
        return float(self.energy[-1] - self.energy[0] - np.sum(self.supplied_energy()))

    def quadrature_error_bound(self) -> float:
        """``(Delta^2 / 12) int |f''| dt`` for f = W' - Q', with f'' from second differences: the size of the
        composite trapezoid error of ``supplied_energy`` summed over the record (uniform sampling)."""
        if len(self.time) < 3:
            return 0.0
        dt = np.diff(self.time)
        delta = float(np.max(dt))
        f = self.supply_rate
        second = np.abs(f[2:] - 2 * f[1:-1] + f[:-2]) / delta ** 2
        return float(delta ** 2 / 12.0 * np.sum(second) * delta)

    def mean(self, t_min: float | None = None, t_max: float | None = None) -> dict:
        """Time averages of u_d and of each rate over t_min <= t <= t_max (steady state: <W'> = <Q'>).

        Parameters
        ----------
        t_min, t_max : float or None, default None
            Window bounds, in sqrt(m sigma^2 / epsilon), inclusive; None: no bound.  An empty window
            raises ``ValueError``.

        Returns
        -------
        dict
            Plain means of ``drift_velocity``, ``work_rate``, ``housekeeping_rate``,
            ``excess_rate_x``, ``excess_rate_y``, ``excess_rate``, ``heat_rate`` and ``supply_rate``.
        """
        m = np.ones(self.time.shape, bool)
        if t_min is not None:
            m &= self.time >= t_min
        if t_max is not None:
            m &= self.time <= t_max
        if not m.any():
            raise ValueError(f"no samples between t_min = {t_min} and t_max = {t_max}")
        names = ("drift_velocity", "work_rate", "housekeeping_rate", "excess_rate_x", "excess_rate_y",
                 "excess_rate", "heat_rate", "supply_rate")
        return {k: float(np.mean(getattr(self, k)[m])) for k in names}

    def plot(self, ax=None):
        """W', Q'_hk, Q'_ex and the finite-difference dE/dt against time.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or None, default None
            Axes to draw into; None: a new figure.

        Returns
        -------
        matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 3))
        ax.plot(self.time, self.work_rate, label=r"$\dot W$")
        ax.plot(self.time, self.housekeeping_rate, label=r"$\dot Q_{\rm hk}$")
        ax.plot(self.time, self.excess_rate, label=r"$\dot Q_{\rm ex}$")
        if len(self.time) > 1:
            tm, dedt, _ = self.energy_rate()
            ax.plot(tm, dedt, "k:", lw=0.8, label=r"$dE/dt$")
        ax.set_xlabel(r"$t$")
        ax.legend(frameon=False)
        return ax


_SERIES_KEYS = ("time", "kinetic_energy_x", "kinetic_energy_y", "drift_velocity")


def energy_balance(source, params, potential_energy=None) -> EnergyBalance:
    """Terms of eq. (ene) along a run.

    From recorded series, sum_i (delta u_i)^2 = 2 K_x / m - N u_d^2 (clipped at 0) and
    sum_i v_i^2 = 2 K_y / m; from snapshots, :func:`energy_rates` of each.

    Parameters
    ----------
    source : Recorder, Mapping or iterable of Snapshot
        A :class:`~warplane.analysis.Recorder` or a dict of recorded ``Simulation.thermo()`` series
        (``time``, ``kinetic_energy_x``, ``kinetic_energy_y``, ``drift_velocity`` and
        ``total_energy`` or ``potential_energy``), or a sequence of snapshots (at least one).
        Times must be strictly increasing.
    params : Params
        The run's parameters: ``V0``, ``ax``, ``ay``, ``mass``; ``N`` for recorded series; the
        potential for snapshots (see :func:`pair_potential_energy`).
    potential_energy : array_like or None, default None
        Only with snapshots: U of each snapshot, in epsilon, shape (number of snapshots,); None:
        computed by :func:`pair_potential_energy` (O(N^2) per snapshot).  Ignored for series.

    Returns
    -------
    EnergyBalance
    """
    V0, ax, ay, m = _friction(params)
    data = source.as_dict() if hasattr(source, "as_dict") else source
    if isinstance(data, dict):
        missing = [k for k in _SERIES_KEYS if k not in data]
        if missing or not ("total_energy" in data or "potential_energy" in data):
            raise ValueError(f"source is missing the series {missing or ['total_energy']}; record "
                             f"{list(_SERIES_KEYS) + ['total_energy']}")
        t = np.asarray(data["time"], dtype=np.float64)
        kx = np.asarray(data["kinetic_energy_x"], dtype=np.float64)
        ky = np.asarray(data["kinetic_energy_y"], dtype=np.float64)
        ud = np.asarray(data["drift_velocity"], dtype=np.float64)
        if "total_energy" in data:
            e = np.asarray(data["total_energy"], dtype=np.float64)
        else:
            e = kx + ky + np.asarray(data["potential_energy"], dtype=np.float64)
        if not hasattr(params, "N"):
            raise ValueError("params must give the particle number N (a warplane.Params) for recorded series")
        n = int(params.N)
        ex = ax * np.maximum(2.0 * kx / m - n * ud ** 2, 0.0)
        ey = ay * 2.0 * ky / m
    else:
        snaps = list(data)
        if not snaps:
            raise ValueError("source must contain at least one snapshot")
        rates = [energy_rates(s, params) for s in snaps]
        if potential_energy is None:
            pot = np.array([pair_potential_energy(s, params) for s in snaps])
        else:
            pot = np.asarray(potential_energy, dtype=np.float64)
            if pot.shape != (len(snaps),):
                raise ValueError(f"potential_energy must have one value per snapshot ({len(snaps)}), got {pot.shape}")
        t = np.array([float(s.time) for s in snaps])
        ud = np.array([r["drift_velocity"] for r in rates])
        e = np.array([r["kinetic_energy"] for r in rates]) + pot
        ex = np.array([r["excess_rate_x"] for r in rates])
        ey = np.array([r["excess_rate_y"] for r in rates])
        n = snaps[0].positions.shape[0]
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("source times must be strictly increasing")
    return EnergyBalance(t, e, ud, n * ax * V0 * ud, n * ax * ud ** 2, ex, ey)
