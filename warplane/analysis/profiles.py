"""Strip profiles along y: density rho_A, temperature T_A, mean velocity <u> (paper eq. T-def, Fig. 3(b)).

A is a horizontal strip of width sigma (here ``strip_width``; n = round(L / strip_width) strips of
width w = L / n tile the box) and length L.  Over frames t in a window [t_min, t_max]:

    rho_A = mean_t N_A(t) / (w L)
    <u>(y_A) = V_A,x,   V_A = mean_t <v>_A(t)                    (the paper's overline{<v>}_A)
    T_A   = mean_t < (m/2) |v_i - V_A|^2 >_A(t)                  (eq. T-def)

with <O>_A(t) = (1/N_A(t)) sum_{i in A} O_i at frame t.

Reading of eq. T-def: the velocity subtracted is the strip's TIME-AVERAGED mean velocity V_A
(overline applied to <v>_A), not the instantaneous <v>_A(t); so T_A also contains the temporal
fluctuations of the strip mean.  ``temperature_instantaneous`` gives the other reading,
mean_t < (m/2) |v_i - <v>_A(t)|^2 >_A(t), for comparison; the two differ by
(m/2) mean_t |<v>_A(t) - V_A|^2.  T_A is the kinetic energy per particle in the co-moving frame
(two velocity components: k_B T by equipartition in 2D).  Time means of strip averages run over the
frames in which the strip is occupied (N_A > 0); rho_A over all frames.  Everything is
accumulated in one pass with the identity T_A = (m/2) [mean_t <|v|^2>_A - |V_A|^2].
"""

from __future__ import annotations

import numpy as np

from ._common import bin_index, check_snapshot, n_bins, positive

__all__ = ["Profiles", "profiles", "temperature_profile"]


class Profiles:
    """Time-averaged strip profiles along y: rho_A, T_A (eq. (T-def)) and <u> (paper Fig. 3(b)).

    ``accumulate(snapshot)`` adds a frame; the results are properties (NaN for strips never
    occupied).  :meth:`from_arrays` wraps stored, already time-averaged profiles (e.g. those a
    long run wrote) in the same result properties.

    Parameters
    ----------
    L : float
        Box side, in sigma; > 0.  Every accumulated snapshot must have this L.
    strip_width : float, default 1.0
        Requested strip width, in sigma, in (0, L] (the paper: sigma); n = round(L / strip_width)
        strips of width L / n.
    mass : float, default 1.0
        Particle mass m of eq. (T-def); > 0.
    t_min, t_max : float or None, default None
        Only frames with t_min <= snapshot.time <= t_max are accumulated, in
        sqrt(m sigma^2 / epsilon) (the paper: 5000 .. 10000); None: no bound.  t_max >= t_min.
    """

    def __init__(self, L: float, strip_width: float = 1.0, mass: float = 1.0,
                 t_min: float | None = None, t_max: float | None = None):
        self.L = positive("L", L)
        self.n_strips = n_bins(self.L, strip_width, "strip_width")
        self.strip_width = self.L / self.n_strips
        self.mass = positive("mass", mass)
        self.t_min, self.t_max = t_min, t_max
        if t_min is not None and t_max is not None and t_max < t_min:
            raise ValueError(f"t_max must be >= t_min, got t_min = {t_min}, t_max = {t_max}")
        n = self.n_strips
        self.n_frames = 0
        self._count = np.zeros(n)                    # sum_t N_A
        self._count_pm = np.zeros((2, n))            # sum_t N_A for s = +1, -1
        self._occupied = np.zeros(n)                 # number of frames with N_A > 0
        self._mean_v = np.zeros((n, 2))              # sum_t <v>_A
        self._mean_v2 = np.zeros((n, 2))             # sum_t <u^2>_A, <v^2>_A
        self._inst = np.zeros((n, 2))                # sum_t (<u^2>_A - <u>_A^2), same for v
        self._stored = None                          # from_arrays: {result name: (n_strips,) array}

    @classmethod
    def from_arrays(cls, L: float, density, temperature, mean_u, y=None, mean_v=None, density_plus=None,
                    density_minus=None, n_frames: int | None = None) -> "Profiles":
        """Profiles whose results are stored arrays (e.g. those of :meth:`as_dict` saved by a run).

        The properties ``y``, ``density``, ``temperature``, ``mean_u`` (and ``mean_v``,
        ``mean_velocity``, ``density_plus``, ``density_minus`` when given), :meth:`as_dict` (the
        stored entries) and :meth:`plot` are available (so :func:`warplane.render.figure_lanes`
        draws them).  Not available, since the sums over frames are not stored:
        :meth:`accumulate`, ``temperature_components``, ``temperature_instantaneous`` and the
        properties of arrays not given raise ``ValueError``.  ``n_strips`` is the length of
        ``density``, ``strip_width`` is L / n_strips, ``n_frames`` the given count (None: unknown);
        ``t_min`` and ``t_max`` are None.

        Parameters
        ----------
        L : float
            Box side, in sigma; > 0.
        density : array_like
            Shape (n_strips,), n_strips >= 1. rho_A of each strip (:attr:`density`); finite, >= 0.
        temperature : array_like
            Shape (n_strips,). T_A of eq. (T-def) (:attr:`temperature`); NaN for strips never occupied.
        mean_u : array_like
            Shape (n_strips,). overline{<u>} of each strip (:attr:`mean_u`); NaN for strips never occupied.
        y : array_like or None, default None
            Shape (n_strips,). The strip centres, checked against (arange(n_strips) + 0.5) * L / n_strips
            (the strips tile the box); None: not checked.
        mean_v : array_like or None, default None
            Shape (n_strips,). The y component of the strips' mean velocity (:attr:`mean_v`); None: not stored.
        density_plus, density_minus : array_like or None, default None
            Shape (n_strips,). Partial densities of s = +1 and s = -1 particles (:attr:`density_plus`,
            :attr:`density_minus`); finite, >= 0.  None: not stored.
        n_frames : int or None, default None
            How many frames the profiles average (kept as ``n_frames``, for the record); >= 1.
            None: unknown.

        Returns
        -------
        Profiles
        """
        L = positive("L", L)
        rho = np.array(density, dtype=np.float64)
        if rho.ndim != 1 or rho.size < 1:
            raise ValueError(f"density must be a 1-D array of one value per strip, got shape {rho.shape}")
        n = rho.size
        if n_frames is not None:
            if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
                raise ValueError(f"n_frames must be an integer >= 1 or None, got {n_frames!r}")
            n_frames = int(n_frames)
        prof = cls(L, strip_width=L / n)
        stored = {}
        given = {"density": rho, "temperature": temperature, "mean_u": mean_u, "mean_v": mean_v,
                 "density_plus": density_plus, "density_minus": density_minus}
        for name, value in given.items():
            if value is None:
                continue
            a = np.array(value, dtype=np.float64)
            if a.shape != (n,):
                raise ValueError(f"{name} must have one value per strip, shape ({n},) like density, "
                                 f"got shape {a.shape}")
            if name.startswith("density") and not (np.all(np.isfinite(a)) and np.all(a >= 0.0)):
                raise ValueError(f"{name} must be finite and >= 0")
            if np.any(np.isinf(a)):
                raise ValueError(f"{name} must be finite or NaN (strips never occupied), not inf")
            stored[name] = a
        if y is not None:
            yy = np.array(y, dtype=np.float64)
            if yy.shape != (n,) or not np.allclose(yy, prof.y, rtol=0.0, atol=1e-9 * L):
                raise ValueError(f"y must be the {n} strip centres (arange({n}) + 0.5) * L / {n} with L = {L:g}, "
                                 f"got {np.array2string(yy, threshold=6)}")
        prof._stored = stored
        prof.n_frames = n_frames
        return prof

    def _stored_result(self, name: str):
        """The stored array ``name`` of profiles made by :meth:`from_arrays` (None for accumulated ones)."""
        if self._stored is None:
            return None
        if name not in self._stored:
            raise ValueError(f"{name} is not available: these Profiles hold stored arrays (Profiles.from_arrays) "
                             f"{'without ' + name if name in self._OPTIONAL else 'and no sums over frames'}")
        return self._stored[name].copy()

    _OPTIONAL = ("mean_v", "density_plus", "density_minus")

    def __repr__(self) -> str:
        window = "" if self.t_min is None and self.t_max is None else f" t in [{self.t_min}, {self.t_max}]"
        if self._stored is not None:
            window = " from stored arrays"
        return (f"<Profiles L={self.L:g} n_strips={self.n_strips} strip_width={self.strip_width:g} "
                f"frames={self.n_frames}{window}>")

    def accumulate(self, snapshot) -> bool:
        """Add one frame.

        Parameters
        ----------
        snapshot : Snapshot
            The frame, with box side ``L`` equal to the profiles' (else ``ValueError``); its
            ``time`` (0 if absent) is checked against [t_min, t_max].

        Returns
        -------
        bool
            False (and nothing added) when the time is outside [t_min, t_max], else True.
        """
        if self._stored is not None:
            raise ValueError("accumulate() is not available: these Profiles hold stored, time-averaged arrays "
                             "(Profiles.from_arrays), not the sums over frames; accumulate the frames into a new "
                             "Profiles instead")
        x, v, s, L = check_snapshot(snapshot)
        if abs(L - self.L) > 1e-9 * self.L:
            raise ValueError(f"snapshot box L = {L:g} differs from the profiles' L = {self.L:g}")
        t = float(getattr(snapshot, "time", 0.0))
        if (self.t_min is not None and t < self.t_min) or (self.t_max is not None and t > self.t_max):
            return False
        n = self.n_strips
        idx = bin_index(x[:, 1], L, n)
        cnt = np.bincount(idx, minlength=n).astype(np.float64)
        occ = cnt > 0
        inv = np.divide(1.0, cnt, out=np.zeros(n), where=occ)
        mv = np.stack([np.bincount(idx, weights=v[:, k], minlength=n) for k in range(2)], axis=1) * inv[:, None]
        mv2 = np.stack([np.bincount(idx, weights=v[:, k] ** 2, minlength=n) for k in range(2)], axis=1) * inv[:, None]
        self._count += cnt
        self._count_pm[0] += np.bincount(idx[s > 0], minlength=n)
        self._count_pm[1] += np.bincount(idx[s < 0], minlength=n)
        self._occupied += occ
        self._mean_v += mv
        self._mean_v2 += mv2
        self._inst += np.where(occ[:, None], mv2 - mv ** 2, 0.0)
        self.n_frames += 1
        return True

    # ---------------------------------------------------------------- results
    def _need_frames(self):
        if self._stored is None and self.n_frames == 0:
            raise ValueError("no frames accumulated (check t_min / t_max against the snapshots' times)")

    def _strip_time_mean(self, a):
        occ = self._occupied
        out = np.full(a.shape, np.nan)
        m = occ > 0
        out[m] = a[m] / (occ[m][:, None] if a.ndim == 2 else occ[m])
        return out

    @property
    def y(self) -> np.ndarray:
        """Strip centres (n_strips,)."""
        return (np.arange(self.n_strips) + 0.5) * self.strip_width

    @property
    def density(self) -> np.ndarray:
        """rho_A = mean_t N_A / (w L)."""
        stored = self._stored_result("density")
        if stored is not None:
            return stored
        self._need_frames()
        return self._count / (self.n_frames * self.strip_width * self.L)

    @property
    def density_plus(self) -> np.ndarray:
        """Partial density of s = +1 particles per strip."""
        stored = self._stored_result("density_plus")
        if stored is not None:
            return stored
        self._need_frames()
        return self._count_pm[0] / (self.n_frames * self.strip_width * self.L)

    @property
    def density_minus(self) -> np.ndarray:
        """Partial density of s = -1 particles per strip."""
        stored = self._stored_result("density_minus")
        if stored is not None:
            return stored
        self._need_frames()
        return self._count_pm[1] / (self.n_frames * self.strip_width * self.L)

    @property
    def mean_velocity(self) -> np.ndarray:
        """V_A = mean_t <v>_A, (n_strips, 2); NaN for strips never occupied."""
        if self._stored is not None:
            return np.column_stack([self.mean_u, self.mean_v])
        self._need_frames()
        return self._strip_time_mean(self._mean_v)

    @property
    def mean_u(self) -> np.ndarray:
        """x component of the strip's time-averaged mean velocity, overline{<u>}(y) (Fig. 3(b), right)."""
        stored = self._stored_result("mean_u")
        if stored is not None:
            return stored
        return self.mean_velocity[:, 0]

    @property
    def mean_v(self) -> np.ndarray:
        """y component of the strip's time-averaged mean velocity."""
        stored = self._stored_result("mean_v")
        if stored is not None:
            return stored
        return self.mean_velocity[:, 1]

    @property
    def temperature_components(self) -> np.ndarray:
        """(m/2) mean_t <(u - V_x)^2>_A and (m/2) mean_t <(v - V_y)^2>_A, (n_strips, 2)."""
        stored = self._stored_result("temperature_components")
        if stored is not None:
            return stored
        self._need_frames()
        mv = self._strip_time_mean(self._mean_v)
        mv2 = self._strip_time_mean(self._mean_v2)
        return 0.5 * self.mass * np.maximum(mv2 - mv ** 2, 0.0)

    @property
    def temperature(self) -> np.ndarray:
        """T_A of eq. T-def (time-averaged strip velocity subtracted), (n_strips,)."""
        stored = self._stored_result("temperature")
        if stored is not None:
            return stored
        return self.temperature_components.sum(axis=1)

    @property
    def temperature_instantaneous(self) -> np.ndarray:
        """mean_t <(m/2)|v - <v>_A(t)|^2>_A (instantaneous strip velocity subtracted), (n_strips,)."""
        stored = self._stored_result("temperature_instantaneous")
        if stored is not None:
            return stored
        self._need_frames()
        return 0.5 * self.mass * self._strip_time_mean(self._inst).sum(axis=1)

    def as_dict(self) -> dict:
        """The profiles as a dict of (n_strips,) arrays.

        Returns
        -------
        dict
            ``y``, ``density``, ``temperature``, ``mean_u``, ``mean_v``, ``density_plus``,
            ``density_minus``; for profiles made by :meth:`from_arrays`, ``y`` and the arrays given.
        """
        if self._stored is not None:
            return {"y": self.y, **{k: v.copy() for k, v in self._stored.items()}}
        return {"y": self.y, "density": self.density, "temperature": self.temperature,
                "mean_u": self.mean_u, "mean_v": self.mean_v, "density_plus": self.density_plus,
                "density_minus": self.density_minus}

    def plot(self, axes=None):
        """The paper's Fig. 3(b): left rho_A and T_A against y, right <u> against y.

        Parameters
        ----------
        axes : pair of matplotlib.axes.Axes or None, default None
            The (left, right) axes; None: a new 1 x 2 figure.

        Returns
        -------
        pair of matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt

        if axes is None:
            _, axes = plt.subplots(1, 2, figsize=(7, 3), constrained_layout=True)
        a, b = axes
        a.plot(self.y, self.density, "-", label=r"$\rho_A$")
        a.plot(self.y, self.temperature, "--", label=r"$T_A$")
        a.set_xlabel(r"$y/\sigma$")
        a.legend(frameon=False)
        b.plot(self.y, self.mean_u, "-")
        b.axhline(0.0, color="0.8", lw=0.5, zorder=0)
        b.set_xlabel(r"$y/\sigma$")
        b.set_ylabel(r"$\overline{\langle u \rangle}$")
        for ax in axes:
            ax.set_xlim(0, self.L)
        return axes


def profiles(snapshots, L: float | None = None, strip_width: float = 1.0, mass: float = 1.0,
             t_min: float | None = None, t_max: float | None = None) -> Profiles:
    """Strip profiles (eq. (T-def), Fig. 3(b)) of an iterable of snapshots, or of one snapshot.

    Parameters
    ----------
    snapshots : Snapshot or iterable of Snapshot
        One snapshot or several (e.g. ``warplane.io.read_trajectory(path)``); at least one, and at
        least one inside [t_min, t_max].
    L : float or None, default None
        Box side, in sigma; None: that of the first snapshot.
    strip_width : float, default 1.0
        Requested strip width, in sigma, in (0, L] (the paper: sigma); n = round(L / strip_width)
        strips of width L / n.
    mass : float, default 1.0
        Particle mass m of eq. (T-def); > 0.
    t_min, t_max : float or None, default None
        Only frames with t_min <= snapshot.time <= t_max are accumulated, in
        sqrt(m sigma^2 / epsilon) (the paper: 5000 .. 10000); None: no bound.  t_max >= t_min.

    Returns
    -------
    Profiles
    """
    from ..state import Snapshot

    if isinstance(snapshots, Snapshot) or (hasattr(snapshots, "positions") and hasattr(snapshots, "velocities")):
        snapshots = [snapshots]
    try:
        snapshots = list(snapshots)
    except TypeError:
        raise ValueError(f"snapshots must be a warplane.Snapshot or an iterable of them (e.g. "
                         f"warplane.io.read_trajectory(path)), got {type(snapshots).__name__}") from None
    if not snapshots:
        raise ValueError("snapshots must contain at least one snapshot")
    prof = Profiles(check_snapshot(snapshots[0])[3] if L is None else L, strip_width, mass, t_min, t_max)
    for s in snapshots:
        prof.accumulate(s)
    prof._need_frames()
    return prof


def temperature_profile(snapshots, strip_width: float = 1.0, mass: float = 1.0, t_min: float | None = None,
                        t_max: float | None = None):
    """Temperature profile T_A(y) of eq. (T-def) for an iterable of snapshots (see :class:`Profiles`).

    Parameters
    ----------
    snapshots : Snapshot or iterable of Snapshot
        One snapshot or several; at least one inside [t_min, t_max].
    strip_width : float, default 1.0
        Requested strip width, in sigma, in (0, L] (the paper: sigma); n = round(L / strip_width)
        strips of width L / n.
    mass : float, default 1.0
        Particle mass m of eq. (T-def); > 0.
    t_min, t_max : float or None, default None
        Only frames with t_min <= snapshot.time <= t_max are accumulated, in
        sqrt(m sigma^2 / epsilon) (the paper: 5000 .. 10000); None: no bound.  t_max >= t_min.

    Returns
    -------
    y : numpy.ndarray
        Shape (n_strips,). Strip centres, in sigma.
    T : numpy.ndarray
        Shape (n_strips,). T_A, in epsilon (NaN for strips never occupied).
    """
    p = profiles(snapshots, None, strip_width, mass, t_min, t_max)
    return p.y, p.temperature
