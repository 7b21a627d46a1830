"""What the explorer draws, without widgets: the Fig. 2 frame of the current state (particles |
coarse-grained velocity field, :class:`warplane.render.FrameRenderer`), the Phi(t) and u_d(t)
strips, and their encoding as JPEG / PNG bytes for an image widget.

:class:`Drawing` keeps one frame renderer for the current parameters (the caption names V0 and
a_y/a_x, the colour scale runs to V0) and builds a new one when they change; the strips are one
small matplotlib figure on an Agg canvas, redrawn each frame.
"""

from __future__ import annotations

import io
import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..params import Params
from ..render import FrameRenderer
from ..validation import require_choice, require_int

__all__ = ["Drawing", "encode_image", "IMAGE_FORMATS"]

IMAGE_FORMATS = ("jpeg", "png")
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
    """

    def __init__(self, width_px: int = 768, cell_size: float = 2.0, strip_height_px: int = 150):
        self.width_px = require_int("width_px", width_px, 256, 3840, multiple=16)
        self.cell_size = cell_size
        self.strip_height_px = require_int("strip_height_px", strip_height_px, 80, 1000)
        FrameRenderer(None, cell_size=cell_size, width_px=self.width_px).close()   # check the options now
        self._renderer: FrameRenderer | None = None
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
            change builds a new :class:`~warplane.render.FrameRenderer`.
        """
        if self._renderer is None or params != self._renderer_params:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = FrameRenderer(params, cell_size=self.cell_size, width_px=self.width_px)
            self._renderer_params = params
        return self._renderer.render(snapshot)

    # ------------------------------------------------------------------ the strips
    def _build_strips(self) -> None:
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
        if self._strips is None:
            self._build_strips()
        fig, canvas, axes, lines = self._strips
        t = np.asarray(time, dtype=float)
        series = (np.asarray(order_parameter, dtype=float), np.asarray(drift_velocity, dtype=float))
        if any(len(s) != len(t) for s in series):
            raise ValueError(f"time, order_parameter and drift_velocity must have one length, got "
                             f"{len(t)}, {len(series[0])}, {len(series[1])}")
        limits = self._strip_limits_of(t, series[1], V0)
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
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None
        self._strips = None
