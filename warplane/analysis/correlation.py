"""Spatial correlation of the transverse velocity, C_yy(x, y) (paper eq. correlation, Fig. 6).

    C_yy(x, y) = < v(x0, y0, t) v(x0 + x, y0 + y, t) > / < v(x0, y0, t)^2 >      (eq. correlation)

with <...> the average over time t and positions (x0, y0).  Here v is the coarse-grained y velocity
of :func:`warplane.analysis.velocity_field` (mean v of the particles in square cells tiling the
box; 0 in empty cells).  The spatial average over the periodic box is done by FFT
(Wiener-Khinchin: sum_r v(r) v(r + d) = IFFT |FFT v|^2), numerator and denominator are each averaged
over the accumulated frames, then divided (so C_yy(0, 0) = 1).  The mean of v is not subtracted
(sum_i v_i = 0 in the steady state, paper's Discussion), unless ``subtract_mean=True``.
"""

from __future__ import annotations

import numpy as np

from ._common import positive
from .fields import VelocityField, velocity_field

__all__ = ["VelocityCorrelation", "velocity_correlation", "first_zero_crossing"]


def first_zero_crossing(lags, values) -> float:
    """First lag at which ``values`` goes from > 0 to <= 0, linearly interpolated.

    Used for the first zeros x_c, y_c of C_yy (eq. (correlation)).

    Parameters
    ----------
    lags : array_like
        Shape (n,). Increasing lags (e.g. in sigma).
    values : array_like
        Shape (n,). The function at those lags.

    Returns
    -------
    float
        The interpolated lag of the first sign change; ``lags[0]`` if ``values[0] <= 0``; NaN if
        ``values`` never drops to 0.
    """
    c = np.asarray(values, dtype=np.float64)
    r = np.asarray(lags, dtype=np.float64)
    below = np.nonzero(c <= 0.0)[0]
    if below.size == 0 or below[0] == 0:
        return float("nan") if below.size == 0 else float(r[0])
    k = below[0]
    c0, c1 = c[k - 1], c[k]
    return float(r[k - 1] + (r[k] - r[k - 1]) * c0 / (c0 - c1))


class VelocityCorrelation:
    """Time-averaged C_yy(x, y) of the coarse-grained transverse velocity (eq. (correlation)).

    ``accumulate(snapshot)`` (or a :class:`VelocityField`) adds a frame; all frames must have the
    same L and grid.  The results are properties (``map``, ``along_x``, ``along_y``,
    ``first_zero_x``, ...), which raise ``ValueError`` before the first frame or when the
    transverse velocity is identically zero.  :meth:`from_map` wraps a stored, already
    frame-averaged map (e.g. one written by a long run) in the same result properties.

    Parameters
    ----------
    cell_size : float, default 2.0
        Coarse-graining cell, in sigma; > 0 (and <= L); n = round(L / cell_size) cells per side.
    subtract_mean : bool, default False
        Subtract each frame's spatial mean of v before correlating.
    """

    def __init__(self, cell_size: float = 2.0, subtract_mean: bool = False):
        self.cell_size = positive("cell_size", cell_size)
        self.subtract_mean = bool(subtract_mean)
        self.L = None
        self.n = None
        self.n_frames = 0
        self._num = None
        self._var = 0.0
        self._stored = False          # True: the result of from_map, no sums behind it

    def _refuse_stored(self, what: str):
        if self._stored:
            raise ValueError(f"{what} is not available: this VelocityCorrelation wraps a stored, frame-averaged "
                             "map (VelocityCorrelation.from_map), not the sums over frames; accumulate the "
                             "frames into a new VelocityCorrelation instead")

    def accumulate(self, frame) -> "VelocityCorrelation":
        """Add one frame.

        Parameters
        ----------
        frame : Snapshot or VelocityField
            A snapshot (coarse-grained here with ``cell_size``) or an already coarse-grained
            :class:`VelocityField`; its L and grid must match the earlier frames'.

        Returns
        -------
        VelocityCorrelation
            ``self``, for chaining.
        """
        self._refuse_stored("accumulate()")
        field = frame if isinstance(frame, VelocityField) else velocity_field(frame, self.cell_size)
        n = field.v.shape[0]
        if self.L is None:
            self.L, self.n = field.L, n
            self._num = np.zeros((n, n))
        elif abs(field.L - self.L) > 1e-9 * self.L or n != self.n:
            raise ValueError(f"frame has L = {field.L:g} and {n} cells per side; earlier frames had "
                             f"L = {self.L:g} and {self.n}")
        v = field.v - field.v.mean() if self.subtract_mean else field.v
        fv = np.fft.rfft2(v)
        self._num += np.fft.irfft2(fv * np.conj(fv), s=v.shape) / v.size
        self._var += float(np.mean(v * v))
        self.n_frames += 1
        return self

    def state_dict(self) -> dict:
        """The accumulated sums as arrays (to continue accumulating later, e.g. across a checkpoint).

        Returns
        -------
        dict
            numpy scalars and arrays: ``cell_size``, ``subtract_mean``, ``L``, ``n``, ``n_frames``,
            ``num``, ``var`` (for :meth:`from_state_dict`).  Refused (``ValueError``) for a
            correlation made by :meth:`from_map`, which holds no sums.
        """
        self._refuse_stored("state_dict()")
        n = 0 if self.n is None else self.n
        return {"cell_size": np.float64(self.cell_size), "subtract_mean": np.bool_(self.subtract_mean),
                "L": np.float64(np.nan if self.L is None else self.L), "n": np.int64(n),
                "n_frames": np.int64(self.n_frames), "num": np.zeros((n, n)) if self._num is None else self._num.copy(),
                "var": np.float64(self._var)}

    @classmethod
    def from_state_dict(cls, state) -> "VelocityCorrelation":
        """The correlation whose sums :meth:`state_dict` returned.

        Parameters
        ----------
        state : Mapping
            A dict from :meth:`state_dict` (or an ``npz`` holding its entries).

        Returns
        -------
        VelocityCorrelation
        """
        corr = cls(cell_size=float(state["cell_size"]), subtract_mean=bool(state["subtract_mean"]))
        if int(state["n_frames"]):
            corr.L, corr.n = float(state["L"]), int(state["n"])
            corr._num = np.array(state["num"], dtype=np.float64)
            corr._var = float(state["var"])
            corr.n_frames = int(state["n_frames"])
        return corr

    @classmethod
    def from_map(cls, cmap, dx: float, n_frames: int | None = None,
                 subtract_mean: bool = False) -> "VelocityCorrelation":
        """A correlation whose results come from a stored C_yy map (e.g. a saved :attr:`map`, or a mean of such maps).

        The result properties are then available exactly as after :meth:`accumulate`: ``map``,
        ``map_origin_first``, ``dx``, ``x``, ``y``, ``lags``, ``along_x``, ``along_y``,
        ``first_zero_x``, ``first_zero_y``, :meth:`zero_crossings` and :meth:`plot` (so
        :func:`warplane.render.figure_correlation` draws it).  Not available, since the sums over
        frames are not stored: :meth:`accumulate` and :meth:`state_dict` raise ``ValueError``.
        ``L`` is ``n * dx``, ``cell_size`` is ``dx`` and ``n_frames`` is the given count (None:
        unknown).

        Parameters
        ----------
        cmap : array_like
            Shape (n, n), n >= 1. The frame-averaged, origin-centred C_yy, laid out as :attr:`map`:
            ``cmap[j, i]`` is the lag (x[i], y[j]), x = y = (arange(n) - n // 2) * dx, normalised at
            the origin (``cmap[n // 2, n // 2]`` = C_yy(0, 0) = 1); finite.
        dx : float
            Lag spacing = coarse-graining cell width, in sigma; > 0 (the map's :attr:`dx`).
        n_frames : int or None, default None
            How many frames the map averages (kept as ``n_frames``, for the record); >= 1.  None:
            unknown.
        subtract_mean : bool, default False
            Whether the map was made with each frame's mean of v subtracted (kept as
            ``subtract_mean``, for the record; nothing is recomputed).

        Returns
        -------
        VelocityCorrelation
        """
        dx = positive("dx", dx)
        m = np.array(cmap, dtype=np.float64)
        if m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] < 1:
            raise ValueError(f"cmap must be a square (n, n) map with n >= 1, got shape {m.shape}")
        if not np.all(np.isfinite(m)):
            raise ValueError("cmap must be finite (a map with NaN or inf is not a C_yy)")
        n = m.shape[0]
        origin = m[n // 2, n // 2]
        if abs(origin - 1.0) > 1e-9:
            raise ValueError(f"cmap must be normalised at the origin (cmap[n // 2, n // 2] = C_yy(0, 0) = 1, "
                             f"the layout of VelocityCorrelation.map), got {origin!r} there")
        if n_frames is not None:
            if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
                raise ValueError(f"n_frames must be an integer >= 1 or None, got {n_frames!r}")
            n_frames = int(n_frames)
        corr = cls(cell_size=dx, subtract_mean=subtract_mean)
        corr.L, corr.n = dx * n, n
        corr._num = np.fft.ifftshift(m)
        corr._var = 1.0
        corr.n_frames = n_frames
        corr._stored = True
        return corr

    def _need(self):
        if self._num is None:
            raise ValueError("no frames accumulated")
        if self._var <= 0.0:
            raise ValueError("the transverse velocity field is identically zero: C_yy is undefined")

    @property
    def dx(self) -> float:
        """Lag spacing = cell width L / n, in sigma."""
        self._need()
        return self.L / self.n

    @property
    def map_origin_first(self) -> np.ndarray:
        """C_yy with the FFT layout: ``[j, i]`` is the lag (i dx, j dx) modulo L."""
        self._need()
        return self._num / self._var

    @property
    def map(self) -> np.ndarray:
        """C_yy, (n, n), origin-centred: ``map[j, i]`` is the lag (x[i], y[j]).

        x = y = (arange(n) - n // 2) * dx, so the origin is at index [n // 2, n // 2]; rows are y
        lags.
        """
        return np.fft.fftshift(self.map_origin_first)

    @property
    def x(self) -> np.ndarray:
        """Lag coordinates of the map's columns, (arange(n) - n // 2) * dx, in sigma."""
        self._need()
        return (np.arange(self.n) - self.n // 2) * self.dx

    @property
    def y(self) -> np.ndarray:
        """Lag coordinates of the map's rows (equal to ``x``), in sigma."""
        return self.x

    @property
    def lags(self) -> np.ndarray:
        """Non-negative lags 0, dx, ..., (n // 2) dx, (n // 2 + 1,), in sigma."""
        return np.arange(self.n // 2 + 1) * self.dx

    @property
    def along_x(self) -> np.ndarray:
        """C_yy(x, y=0) at x = ``lags`` (transverse correlation, the paper's red line in Fig. 6)."""
        return self.map_origin_first[0, : self.n // 2 + 1].copy()

    @property
    def along_y(self) -> np.ndarray:
        """C_yy(x=0, y) at y = ``lags`` (longitudinal, the paper's green dashed line in Fig. 6)."""
        return self.map_origin_first[: self.n // 2 + 1, 0].copy()

    @property
    def first_zero_x(self) -> float:
        """First zero of ``along_x``, in sigma (the paper's x_c ~ 16 at L = 80); NaN if none within half the box."""
        return first_zero_crossing(self.lags, self.along_x)

    @property
    def first_zero_y(self) -> float:
        """First zero of ``along_y``, in sigma (the paper's y_c ~ 30 at L = 80); NaN if none within half the box."""
        return first_zero_crossing(self.lags, self.along_y)

    def zero_crossings(self, still: float = 0.0) -> tuple[float, float, float]:
        """(first_zero_x, first_zero_y, dx), also for a static box.

        Parameters
        ----------
        still : float, default 0.0
            Returned for both zeros when the transverse velocity of every frame is identically zero
            (a static box: no correlation to speak of).

        Returns
        -------
        tuple of float
            (first_zero_x, first_zero_y, dx), in sigma.
        """
        if self._num is None:
            raise ValueError("no frames accumulated")
        if self._var <= 0.0:
            return float(still), float(still), self.L / self.n
        return self.first_zero_x, self.first_zero_y, self.dx

    def plot(self, ax=None, inset: bool = True):
        """The paper's Fig. 6: C_yy(x, 0) (red, solid) and C_yy(0, y) (green, dashed), 2D map inset.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or None, default None
            Axes to draw into; None: a new figure.
        inset : bool, default True
            Add the 2D map of C_yy as an inset.

        Returns
        -------
        matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 3.5))
        ax.plot(self.lags, self.along_x, "r-", label=r"$C_{yy}(x, 0)$")
        ax.plot(self.lags, self.along_y, "g--", label=r"$C_{yy}(0, y)$")
        ax.axhline(0.0, color="0.7", lw=0.5, zorder=0)
        ax.set_xlabel(r"$x/\sigma,\ y/\sigma$")
        ax.set_ylabel(r"$C_{yy}$")
        ax.legend(frameon=False, loc="upper right")
        if inset:
            ins = ax.inset_axes([0.45, 0.35, 0.3, 0.4])
            h = 0.5 * self.dx
            ins.imshow(self.map, origin="lower", cmap="RdBu_r", vmin=-1, vmax=1,
                       extent=(self.x[0] - h, self.x[-1] + h, self.y[0] - h, self.y[-1] + h))
            ins.set_xticks([])
            ins.set_yticks([])
        return ax


def velocity_correlation(snapshots, cell_size: float = 2.0, subtract_mean: bool = False) -> VelocityCorrelation:
    """C_yy (eq. (correlation)) averaged over an iterable of snapshots.

    Parameters
    ----------
    snapshots : iterable of Snapshot or VelocityField
        At least one frame, all with the same L.
    cell_size : float, default 2.0
        Coarse-graining cell, in sigma; > 0 (and <= L).
    subtract_mean : bool, default False
        Subtract each frame's spatial mean of v before correlating.

    Returns
    -------
    VelocityCorrelation
    """
    c = VelocityCorrelation(cell_size, subtract_mean)
    for s in snapshots:
        c.accumulate(s)
    if c.n_frames == 0:
        raise ValueError("snapshots must contain at least one snapshot")
    return c
