"""Movie frames laid out like the paper's Fig. 2: particles (left) and velocity field (right).

:class:`FrameRenderer` builds one matplotlib figure on an Agg canvas once: axes, ticks, colour bar
and the parameter caption are drawn once into a saved background; per frame only the disc paths,
the quiver's U, V, C and the time label change and are blitted onto that background.
:func:`render_frame` is the one-shot form.
"""

from __future__ import annotations

import math

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ..analysis import velocity_field
from ..params import Params
from ._checks import check_params_snapshot, positive_int, positive_number
from ._panels import BACKGROUND, FieldArtist, ParticleArtist

__all__ = ["FrameRenderer", "render_frame"]

_DPI = 100.0


def _ceil16(x: float) -> int:
    return int(16 * math.ceil(x / 16.0 - 1e-9))


def _nice_ceil(x: float) -> float:
    """Smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten that is >= x."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    e = 10.0 ** math.floor(math.log10(x))
    for m in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10):
        if m * e >= x * (1 - 1e-12):
            return m * e
    return 10 * e


class FrameRenderer:
    """Renders snapshots to (H, W, 3) uint8 frames like the paper's Fig. 2 (one figure, reused).

    Left panel: particles as discs of diameter sigma (s = +1 blue, s = -1 white); right panel: the
    coarse-grained velocity field, arrows coloured by ``|<v>|``.  Attributes ``figure``,
    ``particle_axes``, ``field_axes``, ``norm``, ``cmap`` exist once the figure is built (at
    construction when ``params`` is given, else at the first frame).  Calling the renderer is
    :meth:`render`.

    Parameters
    ----------
    params : Params or None, default None
        Gives sigma (disc diameter), the caption (V0, friction_ratio, L, N) and the default colour
        scale (0 .. V0).  None: the caption shows L and N of the first snapshot and discs have
        diameter 1.
    cell_size : float, default 2.0
        Coarse-graining cell of :func:`warplane.analysis.velocity_field`, in sigma;
        0 < cell_size <= L.
    width_px : int, default 1024
        Frame width in pixels, a multiple of 16 in [256, 3840]; the height follows (a multiple of 16).
    speed_max : float or None, default None
        Top of the colour scale of ``|<v>|``, in sqrt(epsilon / m); > 0 (values above are drawn in
        the top colour).  None: V0 from ``params`` (when > 0), else a rounded-up maximum of the
        first frame's field.  Fixed after the first frame so that colours mean the same speed
        throughout a movie.
    cmap : str, default "viridis"
        Matplotlib colormap name for the arrow colours.
    """

    def __init__(self, params: Params | None = None, cell_size: float = 2.0, width_px: int = 1024,
                 speed_max: float | None = None, cmap: str = "viridis"):
        if params is not None and not isinstance(params, Params):
            raise ValueError(f"params must be a warplane.Params or None, got {type(params).__name__}")
        self.params = params
        self.cell_size = positive_number("cell_size", cell_size)
        if params is not None and self.cell_size > params.L:
            raise ValueError(f"cell_size must be in (0, L = {params.L:g}], got {cell_size!r}")
        self.width_px = positive_int("width_px", width_px, low=256, high=3840, multiple=16)
        self.speed_max = positive_number("speed_max", speed_max, allow_none=True)
        if cmap not in matplotlib.colormaps:
            raise ValueError(f"cmap must be a matplotlib colormap name, got {cmap!r}")
        self.cmap = cmap
        self.sigma = params.sigma if params is not None else 1.0
        self.L: float | None = None
        self.N: int | None = None
        self.figure = None
        self._field = None
        self._background = None
        if params is not None:
            self._build(params.L, params.N)

    # ------------------------------------------------------------------ layout
    @property
    def shape(self) -> tuple[int, int, int]:
        """(H, W, 3) of the frames (needs the figure built)."""
        if self.figure is None:
            raise RuntimeError("the frame size is known once the box side is (params or a first frame)")
        return (self.height_px, self.width_px, 3)

    def _build(self, L: float, N: int) -> None:
        self.L, self.N = float(L), int(N)
        W = self.width_px
        s = W / 1024.0
        lm, gap, cbgap, cbw, cbr, rm = 40 * s, 48 * s, 12 * s, 16 * s, 50 * s, 6 * s
        cap, bot, top = 34 * s, 28 * s, 8 * s
        P = (W - lm - gap - cbgap - cbw - cbr - rm) / 2.0
        H = _ceil16(P + cap + bot + top)
        self.height_px = H
        bot += (H - (P + cap + bot + top)) / 2.0   # centre the panels vertically in the spare pixels
        fig = Figure(figsize=(W / _DPI, H / _DPI), dpi=_DPI, facecolor="white")
        canvas = FigureCanvasAgg(fig)
        fs = 9.0 * s
        self.figure, self._canvas = fig, canvas

        def box(x0, y0, w, h):
            return [x0 / W, y0 / H, w / W, h / H]

        ticks = [0.0, L / 2.0, L]
        labels = [f"{t:g}" for t in ticks]
        self.particle_axes = ax1 = fig.add_axes(box(lm, bot, P, P))
        self.field_axes = ax2 = fig.add_axes(box(lm + P + gap, bot, P, P))
        cax = fig.add_axes(box(lm + 2 * P + gap + cbgap, bot, cbw, P))
        for ax in (ax1, ax2):
            ax.set_xlim(0.0, L)
            ax.set_ylim(0.0, L)
            ax.set_xticks(ticks, labels)
            ax.set_yticks(ticks, labels)
            ax.tick_params(labelsize=0.9 * fs, length=3 * s, width=0.6 * s, pad=2 * s)
            for sp in ax.spines.values():
                sp.set_linewidth(0.9 * s)
                sp.set_color("#202020")
        ax1.set_facecolor(BACKGROUND)
        ax2.set_facecolor("white")
        ax1.set_title("particles", fontsize=fs, pad=3 * s)
        ax2.set_title("velocity field", fontsize=fs, pad=3 * s)
        top_v = self.speed_max if self.speed_max is not None else (
            self.params.V0 if self.params is not None and self.params.V0 > 0 else 1.0)
        self.norm = Normalize(0.0, top_v)
        self._colorbar = fig.colorbar(ScalarMappable(self.norm, self.cmap), cax=cax)
        self._colorbar.set_label(r"$|\langle \mathbf{v} \rangle|$", fontsize=fs)
        cax.tick_params(labelsize=0.9 * fs, length=3 * s, width=0.6 * s)
        p = self.params
        if p is not None:
            cap_text = (rf"$V_0$ = {p.V0:g}    $a_y/a_x$ = {p.friction_ratio:g}    "
                        rf"$L$ = {p.L:g}    $N$ = {p.N}")
        else:
            cap_text = rf"$L$ = {L:g}    $N$ = {N}"
        y_cap = 1.0 - (cap * 0.5) / H
        fig.text(1.0 - (cbr + rm) / W, y_cap, cap_text, ha="right", va="center", fontsize=1.1 * fs)
        self._time_text = fig.text(lm / W, y_cap, "", ha="left", va="center", fontsize=1.1 * fs,
                                   animated=True)
        self._particles = ParticleArtist(ax1, self.sigma, animated=True)
        canvas.draw()
        self._background = canvas.copy_from_bbox(fig.bbox)

    # ------------------------------------------------------------------ per frame
    def render(self, snapshot) -> np.ndarray:
        """The frame of one snapshot.

        Parameters
        ----------
        snapshot : Snapshot
            The state to draw (positions in [0, L), velocities, species, box side ``L``, ``time`` for
            the label); its L and N must match ``params`` when given (and the renderer's first frame).

        Returns
        -------
        numpy.ndarray of uint8
            Shape (H, W, 3). A new RGB array (see :attr:`shape`).
        """
        L = getattr(snapshot, "L", None)
        if L is None or not hasattr(snapshot, "positions"):
            raise ValueError(f"snapshot must be a warplane.Snapshot, got {type(snapshot).__name__}")
        check_params_snapshot(self.params, snapshot)
        field = velocity_field(snapshot, cell_size=self.cell_size)    # warplane.analysis
        if self.figure is None:
            self._build(float(snapshot.L), len(snapshot.species))
        elif not math.isclose(float(snapshot.L), self.L, rel_tol=1e-9):
            raise ValueError(f"snapshot box side L = {snapshot.L:g} differs from this renderer's L = {self.L:g}")
        if self._field is None:
            if self.speed_max is None and (self.params is None or self.params.V0 <= 0):
                top = float(np.max(field.speed)) if field.speed.size else 1.0
                self.norm.vmax = _nice_ceil(top)
                self._colorbar.update_normal(self._colorbar.mappable)
                self._canvas.draw()
                self._background = self._canvas.copy_from_bbox(self.figure.bbox)
            self._field = FieldArtist(self.field_axes, field, self.norm, self.cmap, animated=True)
        else:
            self._field.update(field)
        self._particles.update(snapshot.positions, snapshot.species, self.L)
        self._time_text.set_text(f"t = {float(getattr(snapshot, 'time', 0.0)):.2f}")
        return self._blit()

    __call__ = render

    def _blit(self) -> np.ndarray:
        c = self._canvas
        c.restore_region(self._background)
        ax1 = self.particle_axes
        self._particles.draw()
        for sp in ax1.spines.values():       # box outline over the discs cut by the boundary
            ax1.draw_artist(sp)
        self.field_axes.draw_artist(self._field.quiver)
        self.figure.draw_artist(self._time_text)
        buf = np.asarray(c.buffer_rgba())
        return np.ascontiguousarray(buf[..., :3])

    # ------------------------------------------------------------------ helpers
    def pixel_of(self, panel: str, x, y):
        """Image (row, col) of data point(s) (x, y) in a panel.

        Parameters
        ----------
        panel : {"particles", "field"}
            The left (particles) or right (velocity field) panel.
        x, y : float or array_like
            Data coordinates, in sigma.

        Returns
        -------
        row, col : int or numpy.ndarray of int
            Pixel indices into the frame; ints for scalar ``x``, arrays otherwise.
        """
        if self.figure is None:
            raise RuntimeError("the figure is built once the box side is known")
        if panel not in ("particles", "field"):
            raise ValueError(f"panel must be 'particles' or 'field', got {panel!r}")
        ax = self.particle_axes if panel == "particles" else self.field_axes
        pts = ax.transData.transform(np.column_stack([np.ravel(x), np.ravel(y)]))
        col = np.floor(pts[:, 0]).astype(int)
        row = np.floor(self.height_px - pts[:, 1]).astype(int)
        if np.ndim(x) == 0:
            return int(row[0]), int(col[0])
        return row, col

    def close(self) -> None:
        """Release the figure."""
        self.figure = None
        self._canvas = None
        self._background = None


def render_frame(snapshot, params: Params | None = None, cell_size: float = 2.0, width_px: int = 1024,
                 speed_max: float | None = None, cmap: str = "viridis") -> np.ndarray:
    """One frame like the paper's Fig. 2 (particles | velocity field), (H, W, 3) uint8.

    For many frames use one :class:`FrameRenderer`.

    Parameters
    ----------
    snapshot : Snapshot
        The state to draw (positions in [0, L), velocities, species, box side ``L``, ``time`` for
        the label); its L and N must match ``params`` when given (and the renderer's first frame).
    params : Params or None, default None
        Gives sigma (disc diameter), the caption (V0, friction_ratio, L, N) and the default colour
        scale (0 .. V0).  None: the caption shows L and N of the first snapshot and discs have
        diameter 1.
    cell_size : float, default 2.0
        Coarse-graining cell of :func:`warplane.analysis.velocity_field`, in sigma;
        0 < cell_size <= L.
    width_px : int, default 1024
        Frame width in pixels, a multiple of 16 in [256, 3840]; the height follows (a multiple of 16).
    speed_max : float or None, default None
        Top of the colour scale of ``|<v>|``, in sqrt(epsilon / m); > 0 (values above are drawn in
        the top colour).  None: V0 from ``params`` (when > 0), else a rounded-up maximum of the
        first frame's field.  Fixed after the first frame so that colours mean the same speed
        throughout a movie.
    cmap : str, default "viridis"
        Matplotlib colormap name for the arrow colours.

    Returns
    -------
    numpy.ndarray of uint8
        Shape (H, W, 3).
    """
    r = FrameRenderer(params, cell_size=cell_size, width_px=width_px, speed_max=speed_max, cmap=cmap)
    try:
        return r.render(snapshot)
    finally:
        r.close()
