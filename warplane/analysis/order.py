"""Lane order parameter Phi (paper eq. def-phi).

The box is sliced into strips of width ``strip_width`` (the paper: sigma) parallel to x (binned in
y).  With n+_i, n-_i the numbers of s = +1 / s = -1 particles in strip i,

    Phi = < (1/N_s) sum_i |n+_i - n-_i| / (n+_i + n-_i) >                          (eq. def-phi)

where the sum runs over the non-empty strips (N_s of them) and <...> is a long-time average in the
steady state.  The strip count is round(L / strip_width) so that the strips tile the periodic box;
this is the rule of the device reduction behind ``Simulation.thermo()["order_parameter"]``.

``axis="y"`` uses strips parallel to y (binned in x) instead: it is large for the jammed state,
whose interfaces are perpendicular to the drive, and small for lanes.
"""

from __future__ import annotations

import math

import numpy as np

from ..validation import require_choice
from ._common import bin_index, check_snapshot, n_bins, positive

__all__ = ["order_parameter", "strip_composition", "random_mixture_order_parameter", "OrderParameter",
           "time_average", "order_parameter_series"]

_AXES = ("x", "y")


def _check_axis(axis):
    return require_choice("axis", axis, _AXES, note="'x': strips parallel to x, lanes; 'y': strips parallel "
                                                    "to y, jammed")


def strip_composition(snapshot, axis: str = "x", strip_width: float | None = None):
    """Numbers n+_i, n-_i of s = +1 and s = -1 particles per strip (eq. (def-phi)).

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) in {+1, -1} and box
        side ``L`` (a :class:`warplane.Snapshot`).
    axis : {"x", "y"}, default "x"
        "x": strips parallel to x, binned in y (the paper's definition); "y": strips parallel to y.
    strip_width : float or None, default None
        Strip width, in sigma, in (0, L]; None: 1 (sigma, the paper's choice).  The box is cut into
        n_strips = round(L / strip_width) strips of width L / n_strips.

    Returns
    -------
    n_plus, n_minus : numpy.ndarray
        Shape (n_strips,). Counts per strip (int).
    """
    _check_axis(axis)
    x, _, s, L = check_snapshot(snapshot)
    width = 1.0 if strip_width is None else strip_width
    n = n_bins(L, width, "strip_width")
    idx = bin_index(x[:, 1] if axis == "x" else x[:, 0], L, n)
    plus = np.bincount(idx[s > 0], minlength=n)
    minus = np.bincount(idx[s < 0], minlength=n)
    return plus, minus


def order_parameter(snapshot, axis: str = "x", strip_width: float | None = None) -> float:
    """Instantaneous Phi of one snapshot (eq. (def-phi) without the time average).

    axis="x": strips parallel to x (the paper's definition; 1 for perfect lanes along x).
    axis="y": strips parallel to y (1 for domains segregated along x, the jammed state).
    Empty strips are left out of the average.

    Parameters
    ----------
    snapshot : Snapshot
        Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) in {+1, -1} and box
        side ``L`` (a :class:`warplane.Snapshot`).
    axis : {"x", "y"}, default "x"
        "x": strips parallel to x, binned in y (the paper's definition); "y": strips parallel to y.
    strip_width : float or None, default None
        Strip width, in sigma, in (0, L]; None: 1 (sigma, the paper's choice).  The box is cut into
        n_strips = round(L / strip_width) strips of width L / n_strips.

    Returns
    -------
    float
        Phi in [0, 1]; 0.0 for a snapshot without particles.
    """
    plus, minus = strip_composition(snapshot, axis, strip_width)
    tot = plus + minus
    occ = tot > 0
    if not occ.any():
        return 0.0
    return float(np.mean(np.abs(plus[occ] - minus[occ]) / tot[occ]))


def random_mixture_order_parameter(particles_per_strip) -> float:
    """Expected Phi (eq. (def-phi)) of a random mixture: ``E|n+ - n-| / n`` for n+ ~ Binomial(n, 1/2).

    Exact sum over the binomial; for large n it tends to sqrt(2 / (pi n)).  This is the finite-size
    floor of Phi for a randomly mixed configuration (the paper's "Phi around 0.1 in the non-flow
    phase" at n = L / sigma * rho sigma^2 = 80 particles per strip: sqrt(2/(80 pi)) = 0.089).

    Parameters
    ----------
    particles_per_strip : int
        n, the number of particles in a strip; an integer >= 1 (an integral float is accepted).

    Returns
    -------
    float
        The expected Phi, in (0, 1].
    """
    if isinstance(particles_per_strip, bool) or not float(particles_per_strip).is_integer() or particles_per_strip < 1:
        raise ValueError(f"particles_per_strip must be an integer >= 1, got {particles_per_strip!r}")
    n = int(particles_per_strip)
    k = np.arange(n + 1)
    logp = (np.array([math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) for i in k])
            - n * math.log(2.0))
    return float(np.sum(np.exp(logp) * np.abs(2 * k - n)) / n)


def time_average(time, values, t_min: float | None = None, t_max: float | None = None) -> float:
    """Plain mean of ``values`` over the samples with t_min <= time <= t_max (the bracket of eq. (def-phi)).

    Samples are assumed equally spaced in time (as a Recorder produces them).

    Parameters
    ----------
    time : array_like
        Shape (n,). Sample times, in sqrt(m sigma^2 / epsilon).
    values : array_like
        Shape (n,). The series to average.
    t_min, t_max : float or None, default None
        Window bounds, inclusive; None: no bound.  An empty window raises ``ValueError``.

    Returns
    -------
    float
    """
    t = np.asarray(time, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError(f"time and values must be 1-D of equal length, got {t.shape} and {y.shape}")
    m = np.ones(t.shape, bool)
    if t_min is not None:
        m &= t >= t_min
    if t_max is not None:
        m &= t <= t_max
    if not m.any():
        raise ValueError(f"no samples in the window t_min = {t_min}, t_max = {t_max} "
                         f"(samples span {t.min() if t.size else float('nan')} .. {t.max() if t.size else float('nan')})")
    return float(y[m].mean())


def order_parameter_series(source, axis: str = "x"):
    """(time, Phi) arrays (eq. (def-phi), instantaneous) from a Recorder or a dict of recorded series.

    Reads the device-reduced ``order_parameter`` (axis="x") or ``order_parameter_y`` (axis="y").

    Parameters
    ----------
    source : Recorder or Mapping
        A :class:`~warplane.analysis.Recorder` or a mapping with a ``time`` series and the
        order-parameter series of ``axis``.
    axis : {"x", "y"}, default "x"
        "x": strips parallel to x (the paper's Phi); "y": strips parallel to y.

    Returns
    -------
    time, phi : numpy.ndarray
        float64 arrays.
    """
    _check_axis(axis)
    key = "order_parameter" if axis == "x" else "order_parameter_y"
    data = source.as_dict() if hasattr(source, "as_dict") else source
    try:
        t, phi = data["time"], data[key]
    except (KeyError, TypeError):
        raise ValueError(f"source must be a Recorder or a mapping with 'time' and {key!r} series") from None
    return np.asarray(t, dtype=np.float64), np.asarray(phi, dtype=np.float64)


class OrderParameter:
    """Phi along a trajectory, computed on the host from snapshots (eq. (def-phi)).

    ``accumulate(snapshot)`` appends Phi_x and Phi_y of one frame; ``time``, ``values`` (Phi_x),
    ``values_y`` (Phi_y) are arrays; ``mean(t_min, t_max)`` is the paper's long-time average.

    Parameters
    ----------
    strip_width : float or None, default None
        Strip width, in sigma; > 0 (and <= L of the snapshots).  None: 1 (sigma, the paper's choice).
    """

    def __init__(self, strip_width: float | None = None):
        self.strip_width = None if strip_width is None else positive("strip_width", strip_width)
        self._t: list[float] = []
        self._phi: list[float] = []
        self._phi_y: list[float] = []

    def accumulate(self, snapshot) -> "OrderParameter":
        """Append Phi_x and Phi_y of one frame.

        Parameters
        ----------
        snapshot : Snapshot
            The frame; its ``time`` is recorded (the frame count if it has none).

        Returns
        -------
        OrderParameter
            ``self``, for chaining.
        """
        self._phi.append(order_parameter(snapshot, "x", self.strip_width))
        self._phi_y.append(order_parameter(snapshot, "y", self.strip_width))
        self._t.append(float(getattr(snapshot, "time", len(self._t))))
        return self

    @property
    def time(self) -> np.ndarray:
        """Times of the accumulated frames, in sqrt(m sigma^2 / epsilon), (n_frames,)."""
        return np.asarray(self._t)

    @property
    def values(self) -> np.ndarray:
        """Phi of each frame, strips parallel to x (eq. (def-phi)), (n_frames,)."""
        return np.asarray(self._phi)

    @property
    def values_y(self) -> np.ndarray:
        """Phi of each frame, strips parallel to y, (n_frames,)."""
        return np.asarray(self._phi_y)

    def mean(self, t_min: float | None = None, t_max: float | None = None, axis: str = "x") -> float:
        """The long-time average of Phi, the bracket of eq. (def-phi) (see :func:`time_average`).

        Parameters
        ----------
        t_min, t_max : float or None, default None
            Window bounds, in sqrt(m sigma^2 / epsilon), inclusive; None: no bound.
        axis : {"x", "y"}, default "x"
            Average ``values`` ("x") or ``values_y`` ("y").

        Returns
        -------
        float
        """
        _check_axis(axis)
        return time_average(self.time, self.values if axis == "x" else self.values_y, t_min, t_max)

    def plot(self, ax=None):
        """Phi(t) against time (paper Fig. 5 style), with the Phi bins 0.25, 0.5, 0.75 as guides.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or None, default None
            Axes to draw into; None: a new figure.

        Returns
        -------
        matplotlib.axes.Axes
        """
        return plot_order_parameter(self.time, self.values, ax=ax)


def plot_order_parameter(time, phi, ax=None, **kw):
    """Phi against time with the paper's Phi bins (0, .25, .5, .75, 1) as guides (Fig. 5 style)."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 2.5))
    ax.plot(time, phi, **({"lw": 0.8} | kw))
    for level in (0.25, 0.5, 0.75):
        ax.axhline(level, color="0.8", lw=0.5, zorder=0)
    ax.set_ylim(0, 1)
    ax.set_xlabel(r"$t$")
    ax.set_ylabel(r"$\Phi$")
    return ax
