"""What the explorer draws, without widgets: the Fig. 2 frame of the current state (particles |
coarse-grained velocity field), the Phi(t) and u_d(t) strips, and their encoding as JPEG / PNG bytes
for an image widget.

:class:`Drawing` keeps one frame drawer for the current parameters (the caption names V0 and
a_y/a_x, the colour scale runs to V0) and builds a new one when they change.  By default it draws
with numpy and Pillow (:mod:`warplane.live.raster`, a few ms a frame, so that a GPU's stepping is
not held up); ``backend="matplotlib"`` draws the frame with :class:`warplane.render.FrameRenderer`
and the strips with a small matplotlib figure, as the movies are drawn (tens of ms a frame).
"""

from __future__ import annotations

import io
import math

import numpy as np

from ..params import Params
from ..validation import require_choice, require_int
from .raster import RasterFrame, RasterStrips

__all__ = ["Drawing", "encode_image", "IMAGE_FORMATS", "BACKENDS"]

IMAGE_FORMATS = ("jpeg", "png")
BACKENDS = ("raster", "matplotlib")
_DPI = 100.0


def encode_image(rgb: np.ndarray, fmt: str = "jpeg", quality: int = 85) -> bytes:
    """An (H, W, 3) uint8 image as JPEG or PNG bytes (Pillow, which matplotlib depends on).

    JPEG takes ~3 ms for a 1024 x 496 frame on one CPU core, PNG ~25 ms (and twice the bytes);
    the explorer sends JPEG.

    Parameters
    ----------
    rgb : numpy.ndarray
        The image, shape (H, W, 3), dtype uint8; anything else raises ``ValueError``.
    fmt : {"jpeg", "png"}, default "jpeg"
        The encoding.
    quality : int, default 85
        JPEG quality, 1 .. 95 (PNG: ignored).

    Returns
    -------
    bytes
    """
    from PIL import Image

    fmt = require_choice("fmt", fmt, IMAGE_FORMATS)
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"image must be an (H, W, 3) uint8 array, got {rgb.dtype} {rgb.shape}")
    buf = io.BytesIO()
    if fmt == "jpeg":
        Image.fromarray(rgb).save(buf, "JPEG", quality=require_int("quality", quality, 1, 95))
    else:
        Image.fromarray(rgb).save(buf, "PNG", compress_level=1)
    return buf.getvalue()


class Drawing:
    """The explorer's pictures: :meth:`frame` (Fig. 2 of a snapshot) and :meth:`strips` (Phi(t), u_d(t)).

    Parameters
    ----------
    width_px : int, default 768
        Width of the frame and of the strips, a multiple of 16 in [256, 3840].
    cell_size : float, default 2.0
        Coarse-graining cell of the velocity field, in sigma (as :class:`~warplane.render.FrameRenderer`).
    strip_height_px : int, default 150
        Height of the strips figure, in [80, 1000].
    backend : {"raster", "matplotlib"}, default "raster"
        "raster": numpy and Pillow (:mod:`warplane.live.raster`), ~7 ms for frame, strips and JPEG at
        L = 80 and 768 px on one CPU core; "matplotlib": :class:`warplane.render.FrameRenderer` and
        a matplotlib figure (~50 ms), the look of the movies.
    """

    def __init__(self, width_px: int = 768, cell_size: float = 2.0, strip_height_px: int = 150,
                 backend: str = "raster"):
        self.width_px = require_int("width_px", width_px, 256, 3840, multiple=16)
        self.cell_size = cell_size
        self.strip_height_px = require_int("strip_height_px", strip_height_px, 80, 1000)
        self.backend = require_choice("backend", backend, BACKENDS)
        if self.backend == "matplotlib":      # warplane.render (and its movie and trajectory packages) only here
            from ..render import FrameRenderer

            FrameRenderer(None, cell_size=cell_size, width_px=self.width_px).close()   # check the options now
        elif not (isinstance(cell_size, (int, float)) and not isinstance(cell_size, bool)
                  and math.isfinite(cell_size) and cell_size > 0):
            raise ValueError(f"cell_size must be a positive number, got {cell_size!r}")
        self._renderer = None
        self._renderer_params: Params | None = None
        self._strips = None

    # ------------------------------------------------------------------ the Fig. 2 frame
    def frame(self, snapshot, params: Params) -> np.ndarray:
        """The frame of ``snapshot`` with ``params``' caption and colour scale, (H, W, 3) uint8.

        Parameters
        ----------
        snapshot : warplane.Snapshot
            The state to draw (its L and N those of ``params``).
        params : warplane.Params
            The parameters it runs with: the caption (V0, a_y/a_x) and the colour scale (0 .. V0); a
            change builds a new frame drawer.
        """
        if self._renderer is None or params != self._renderer_params:
            self._close_renderer()
            if self.backend == "raster":
                if not isinstance(params, Params):
                    raise ValueError(f"params must be a warplane.Params, got {type(params).__name__}")
                if not 0 < self.cell_size <= params.L:
                    raise ValueError(f"cell_size must be in (0, L = {params.L:g}], got {self.cell_size!r}")
                self._renderer = RasterFrame(params, cell_size=self.cell_size, width_px=self.width_px)
            else:
                from ..render import FrameRenderer

                self._renderer = FrameRenderer(params, cell_size=self.cell_size, width_px=self.width_px)
            self._renderer_params = params
        return self._renderer.render(snapshot)

    def _close_renderer(self) -> None:
        if self._renderer is not None and not isinstance(self._renderer, RasterFrame):
            self._renderer.close()
        self._renderer = None

    # ------------------------------------------------------------------ the strips
    def _build_strips(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        W, H = self.width_px, self.strip_height_px
        fig = Figure(figsize=(W / _DPI, H / _DPI), dpi=_DPI, facecolor="white")
        canvas = FigureCanvasAgg(fig)
        fs = 8.0 * W / 768.0
        axes = fig.subplots(1, 2, gridspec_kw=dict(left=0.07, right=0.99, bottom=0.28, top=0.86, wspace=0.18))
        lines = []
        for ax, label, colour in zip(axes, (r"$\Phi(t)$", r"$u_d(t)$"), ("#1f4fd1", "#c0392b")):
            ax.set_title(label, fontsize=fs, pad=2)
            ax.set_xlabel("t", fontsize=fs, labelpad=1)
            ax.tick_params(labelsize=0.85 * fs, length=2, pad=1)
            ax.grid(alpha=0.3, linewidth=0.5)
            lines.append(ax.plot([], [], color=colour, linewidth=1.0, animated=True)[0])
        axes[0].set_ylim(0.0, 1.0)
        self._strips = (fig, canvas, axes, lines)
        self._strip_limits = None
        self._strip_background = None

    @staticmethod
    def _strip_limits_of(t: np.ndarray, ud: np.ndarray, V0: float | None) -> tuple:
        """Axis limits that change seldom (so that most frames only blit the two lines): the time axis
        spans a power of two from a start rounded down to an eighth of it; the u_d axis runs from
        min(0, min u_d) to max(V0, max u_d), rounded out to a tenth of its range's power of ten."""
        t0, t1 = (float(t[0]), float(t[-1])) if len(t) else (0.0, 0.0)
        span = 2.0 ** math.ceil(math.log2(max(t1 - t0, 1.0)))
        t0 = math.floor(t0 / (span / 8)) * (span / 8)
        if t1 > t0 + span:
            span *= 2
        fin = ud[np.isfinite(ud)] if len(ud) else ud
        top = max([float(V0) if V0 else 0.0] + ([float(fin.max())] if len(fin) else []))
        low = min([0.0] + ([float(fin.min())] if len(fin) else []))
        if top <= low:
            top = low + 1.0
        q = 10.0 ** math.floor(math.log10(top - low)) / 10.0
        return (t0, t0 + span, math.floor(low / q) * q, math.ceil(1.05 * top / q) * q)

    def strips(self, time, order_parameter, drift_velocity, V0: float | None = None) -> np.ndarray:
        """Phi(t) (0 .. 1) and u_d(t) (0 .. max(V0, max u_d)) side by side, (H, W, 3) uint8.

        Parameters
        ----------
        time, order_parameter, drift_velocity : array_like
            The series, of one length.
        V0 : float or None
            Top of the u_d axis at least (the drift of a box of perfect lanes); None: the data's.
        """
        t = np.asarray(time, dtype=float)
        series = (np.asarray(order_parameter, dtype=float), np.asarray(drift_velocity, dtype=float))
        if any(len(s) != len(t) for s in series):
            raise ValueError(f"time, order_parameter and drift_velocity must have one length, got "
                             f"{len(t)}, {len(series[0])}, {len(series[1])}")
        limits = self._strip_limits_of(t, series[1], V0)
        if self.backend == "raster":
            if self._strips is None:
                self._strips = RasterStrips(self.width_px, self.strip_height_px)
            return self._strips.draw(t, series[0], series[1], limits)
        if self._strips is None:
            self._build_strips()
        fig, canvas, axes, lines = self._strips
        if limits != self._strip_limits:     # axes and ticks drawn again, kept as the background
            for ax in axes:
                ax.set_xlim(limits[0], limits[1])
            axes[1].set_ylim(limits[2], limits[3])
            canvas.draw()
            self._strip_background = canvas.copy_from_bbox(fig.bbox)
            self._strip_limits = limits
        canvas.restore_region(self._strip_background)
        for ax, line, y in zip(axes, lines, series):
            line.set_data(t, y)
            ax.draw_artist(line)
        return np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[..., :3])

    def close(self) -> None:
        """Release the figures."""
        self._close_renderer()
        self._strips = None
