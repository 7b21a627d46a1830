"""The explorer's pictures drawn with numpy and Pillow, fast enough for a GPU's frame rate.

:class:`RasterFrame` draws the Fig. 2 frame laid out as :class:`warplane.render.FrameRenderer` does
(particles | coarse-grained velocity field, colour bar, caption with t, V0 and a_y/a_x), and
:class:`RasterStrips` the Phi(t) and u_d(t) strips, in a few ms where matplotlib takes tens:

* axes, ticks, titles, colour bar and caption are drawn once with Pillow into a kept background;
* particles: antialiased disk stamps (diameter sigma, 4 x 4 sub-pixel phases; s = +1 blue, s = -1
  white with a thin dark edge, the renderer's colours) summed into coverage maps by index arithmetic
  (``numpy.add.at``) on a canvas whose margin is folded onto the opposite side (the periodic box);
  the three coverages, 16 levels each, index a palette of their blends;
* velocity field (:func:`warplane.analysis.velocity_field`): unit arrows coloured by ``|<v>|`` (the
  matplotlib colormap as a table), a fixed set of sample points rotated and written by fancy indexing;
* strips: Pillow polylines over a kept background.  Text: matplotlib's DejaVu Sans.
"""

from __future__ import annotations

import math
import os

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..analysis import velocity_field
from ..params import Params

__all__ = ["RasterFrame", "RasterStrips"]

# the colours of warplane.render._panels: s = +1, s = -1, the white disks' edge, the particle panel
BLUE, WHITE, EDGE, BACKGROUND = (0x1F, 0x4F, 0xD1), (0xFF, 0xFF, 0xFF), (0x26, 0x26, 0x26), (0xC8, 0xC8, 0xC8)
INK, GRID = (0x20, 0x20, 0x20), (0xE4, 0xE4, 0xE4)
_PHASES = 4                     # sub-pixel positions of a disk stamp, per axis
_LEVELS = 16                    # coverage levels of each of the three disk layers


def _palette() -> np.ndarray:
    """(LEVELS^3, 3) uint8: the panel background under blue, then dark edge, then white, at each
    level of coverage (index (blue * LEVELS + edge) * LEVELS + white), as matplotlib paints them."""
    a = np.linspace(0.0, 1.0, _LEVELS)
    c = np.broadcast_to(np.asarray(BACKGROUND, float), (_LEVELS, _LEVELS, _LEVELS, 3)).copy()
    for w, ink in zip((a[:, None, None, None], a[:, None, None], a[:, None]), (BLUE, EDGE, WHITE)):
        c += w * (np.asarray(ink, float) - c)
    return (c.reshape(-1, 3) + 0.5).astype(np.uint8)


def _font(px: float):
    try:                                       # the font of the matplotlib pictures
        import matplotlib

        path = os.path.join(matplotlib.get_data_path(), "fonts", "ttf", "DejaVuSans.ttf")
        return ImageFont.truetype(path, max(6, round(px)))
    except (ImportError, OSError):      # pragma: no cover - matplotlib ships the font
        return ImageFont.load_default()


def _text(draw, xy, text: str, font, anchor: str = "la", fill=INK) -> None:
    """Text with subscripts: ``"V_0"`` draws the 0 lowered and smaller (one character after ``_``)."""
    parts = text.split("_")
    pieces = [(parts[0], False)] + [q for p in parts[1:] for q in ((p[:1], True), (p[1:], False))]
    small = _font(0.72 * font.size) if len(parts) > 1 else font
    width = sum((small if sub else font).getlength(s) for s, sub in pieces)
    x, y = xy
    x -= {"l": 0.0, "m": width / 2, "r": width}[anchor[0]]
    asc = font.getmetrics()[0]
    y -= {"a": 0.0, "m": asc * 0.6, "b": asc}[anchor[1]]
    for s, sub in pieces:
        if s:
            f = small if sub else font
            draw.text((x, y + (0.42 * asc if sub else 0.0)), s, font=f, fill=fill)
            x += f.getlength(s)


def _nice_ticks(lo: float, hi: float, n: int = 4) -> np.ndarray:
    from matplotlib.ticker import MaxNLocator

    t = MaxNLocator(n, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)     # matplotlib's own choice
    return t[(t >= lo - 1e-9 * (hi - lo)) & (t <= hi + 1e-9 * (hi - lo))]


def _label(v: float) -> str:
    return f"{v:g}" if abs(v) >= 1e-12 else "0"


def disk_stamps(diameter_px: float, inner_px: float, phases: int = _PHASES, supersample: int = 8):
    """Antialiased disk stamps: (offsets (m, 2) int as (dy, dx), outer (phases^2, m), inner (phases^2, m)).

    Stamp ``q = qy * phases + qx`` is a disk of diameter ``diameter_px`` (and one of ``inner_px``)
    centred at ``(qx + 0.5) / phases`` right and ``(qy + 0.5) / phases`` up of a pixel's lower left
    corner; offset (dy, dx) is the pixel (row up, column) relative to that pixel; values are the
    covered fraction of each pixel (float32)."""
    h = math.ceil(0.5 * diameter_px) + 1
    k = 2 * h + 1
    sub = (np.arange(k * supersample) + 0.5) / supersample - h           # sub-sample coordinates
    outer = np.empty((phases, phases, k, k), np.float32)
    inner = np.empty_like(outer)
    for qy in range(phases):
        for qx in range(phases):
            cx, cy = (qx + 0.5) / phases, (qy + 0.5) / phases
            r2 = (sub[None, :] - cx) ** 2 + (sub[:, None] - cy) ** 2
            for out, d in ((outer, diameter_px), (inner, inner_px)):
                out[qy, qx] = (r2 <= 0.25 * d * d).reshape(k, supersample, k, supersample).mean(axis=(1, 3))
    keep = np.flatnonzero(outer.reshape(-1, k * k).max(axis=0) > 0)
    dy, dx = np.divmod(keep, k)
    offsets = np.column_stack([dy - h, dx - h])
    return offsets, outer.reshape(-1, k * k)[:, keep], inner.reshape(-1, k * k)[:, keep]


class _Disks:
    """Coverage maps of the disks of one P x P pixel panel of a periodic box of side L."""

    def __init__(self, P: int, L: float, sigma: float):
        self.P, self.scale = P, P / float(L)
        d = sigma * self.scale
        edge = min(max(0.6, d / 14.0), 0.25 * d)     # as FrameRenderer's discs
        self.offsets, self.outer, self.inner = disk_stamps(d, d - 2.0 * edge)
        self.margin = int(np.abs(self.offsets).max())
        self.side = P + 2 * self.margin
        self.flat_offsets = (self.offsets[:, 0] * self.side + self.offsets[:, 1]).astype(np.intp)
        # stamps in palette levels, so that the summed coverage + 0.5, cut at LEVELS - 0.5, truncates to a level
        self.outer, self.inner = ((_LEVELS - 1) * np.stack([self.outer, self.inner])).astype(np.float64)

        self._n = None

    def _buffers(self, n: int, n_white: int) -> None:
        m = len(self.flat_offsets)
        self._n, self._canvas = (n, n_white), np.zeros((3, self.side, self.side))
        self._levels = np.empty((3, self.P, self.P), np.int32)
        self._flat = [np.empty((k, m), np.intp) for k in (n, n_white)]
        self._weights = [np.empty((k, m)) for k in (n, n_white)]
        self._c, self._base = np.empty((n, 2)), np.empty((n, 2), np.intp)

    def levels(self, positions: np.ndarray, plus: np.ndarray) -> np.ndarray:
        """(blue, edge, white) coverage as levels 0 .. LEVELS - 1 of the palette, (3, P, P) int32 (a
        buffer the next call overwrites), row 0 at y = 0.

        Every large array is a buffer kept between frames: fresh ones of a megabyte each frame cost
        more in page faults than the arithmetic."""
        white = np.flatnonzero(~plus)
        if self._n != (len(positions), len(white)):
            self._buffers(len(positions), len(white))
        c, base, canvas = self._c, self._base, self._canvas
        np.multiply(positions, self.scale, out=c)
        c %= self.P
        np.copyto(base, c, casting="unsafe")                 # c >= 0: truncation is floor
        c -= base
        c *= _PHASES
        q = np.minimum(c.astype(np.intp), _PHASES - 1)
        phase = q[:, 1] * _PHASES + q[:, 0]
        A = self.side * self.side
        centre = (base[:, 1] + self.margin) * self.side + (base[:, 0] + self.margin)
        m, P = self.margin, self.P
        canvas.fill(0.0)
        canvas[:, m:m + P, m:m + P] = 0.5                   # rounding to the nearest level
        # blue disks into layer 0, white ones into layer 1 (their dark edge: the full disk), and the
        # white ones' inside into layer 2
        passes = ((np.where(plus, centre, centre + A), self.outer, phase),
                  (centre[white] + 2 * A, self.inner, phase[white]))
        for (start, stamps, ph), flat, w in zip(passes, self._flat, self._weights):
            np.add(start[:, None], self.flat_offsets[None, :], out=flat)
            np.take(stamps, ph, axis=0, out=w)
            np.add.at(canvas.reshape(-1), flat.reshape(-1), w.reshape(-1))
        canvas[:, P:P + m, :] += canvas[:, :m, :]          # the margins folded onto the opposite sides
        canvas[:, m:2 * m, :] += canvas[:, P + m:, :]
        canvas[:, :, P:P + m] += canvas[:, :, :m]
        canvas[:, :, m:2 * m] += canvas[:, :, P + m:]
        out = canvas[:, m:m + P, m:m + P]
        np.minimum(out, _LEVELS - 0.5, out=out)
        np.copyto(self._levels, out, casting="unsafe")       # > 0: truncation is floor
        return self._levels


class _Arrows:
    """The unit arrows of an n x n cell grid: sample points of shaft and head in the arrow's own frame
    (s along, p across), and buffers for their pixels, kept between frames."""

    def __init__(self, cell_px: float, n: int, origin: int, P: int, W: int, H: int):
        length, width = 0.8 * cell_px, max(1.0, 0.12 * cell_px)      # as FrameRenderer's quiver
        head_len, head_w = min(3.6 * 0.12 * cell_px, 0.5 * length), max(3.2 * 0.12 * cell_px, 2.0)
        step, base = 0.7, 0.5 * length - head_len
        pts = [(a, b) for a in np.arange(-0.5 * length, base + 1e-9, step)             # the shaft
               for b in np.arange(-0.5 * (width - 1), 0.5 * (width - 1) + 1e-9, step)]
        for a in np.arange(base, 0.5 * length + 1e-9, step):                       # the head, a filled triangle
            half = 0.5 * (head_w - 1) * (0.5 * length - a) / head_len
            pts += [(a, b) for b in np.arange(-half, half + 1e-9, step)]
        self.s, self.p = (np.array(pts).T).astype(np.float32)
        self.n, self.P, self.W, self.origin, self.trash = n, P, W, origin, H * W   # trash: the pixel after the image
        centres = ((np.arange(n) + 0.5) * cell_px).astype(np.float32)
        self.cx = np.tile(centres, n)[:, None]                          # cell k = j * n + i at (x[i], y[j])
        self.cy = np.repeat(centres, n)[:, None]
        shape = (n * n, len(self.s))
        self.x, self.y, self.t = (np.empty(shape, np.float32) for _ in range(3))
        self.ix, self.iy = np.empty(shape, np.intp), np.empty(shape, np.intp)
        self.colours = np.empty((*shape, 3), np.uint8)

    def pixels(self, ux, uy, empty) -> np.ndarray:
        """Flat pixel index of every sample point of the arrows along (ux, uy) (n * n, M); the empty
        cells' points all go to the pixel after the image."""
        x, y, t, ix, iy = self.x, self.y, self.t, self.ix, self.iy
        ux, uy = ux.astype(np.float32)[:, None], uy.astype(np.float32)[:, None]
        np.multiply(ux, self.s, out=x)
        np.multiply(uy, self.p, out=t)
        x -= t
        x += self.cx
        np.multiply(uy, self.s, out=y)
        np.multiply(ux, self.p, out=t)
        y += t
        y += self.cy
        np.clip(x, 0, self.P - 1, out=x)
        np.clip(y, 0, self.P - 1, out=y)
        np.copyto(ix, x, casting="unsafe")                 # >= 0: truncation is floor
        np.copyto(iy, y, casting="unsafe")
        np.subtract(self.origin + (self.P - 1) * self.W, iy * self.W, out=iy)   # image rows run down
        ix += iy
        ix[empty] = self.trash
        return ix


class RasterFrame:
    """The Fig. 2 frame of one parameter set: ``render(snapshot)`` -> (H, W, 3) uint8.

    Parameters
    ----------
    params : warplane.Params
        L, N, sigma, and the caption (V0, a_y/a_x) and colour scale (0 .. V0, or 1 at V0 = 0).
    cell_size : float, default 2.0
        Coarse-graining cell of the velocity field, in sigma.
    width_px : int, default 768
        Frame width, a multiple of 16; the height follows as in :class:`warplane.render.FrameRenderer`.
    cmap : str, default "viridis"
        Matplotlib colormap of the arrow colours.
    """

    def __init__(self, params: Params, cell_size: float = 2.0, width_px: int = 768, cmap: str = "viridis"):
        import matplotlib

        if not isinstance(params, Params):
            raise ValueError(f"params must be a warplane.Params, got {type(params).__name__}")
        self.params, self.cell_size, self.width_px = params, float(cell_size), int(width_px)
        self.lut = (matplotlib.colormaps[cmap](np.linspace(0.0, 1.0, 256))[:, :3] * 255 + 0.5).astype(np.uint8)
        self.speed_max = params.V0 if params.V0 > 0 else 1.0
        W = self.width_px
        s = W / 1024.0
        lm, gap, cbgap, cbw, cbr, rm = 40 * s, 48 * s, 12 * s, 16 * s, 50 * s, 6 * s
        cap, bot, top = 34 * s, 28 * s, 8 * s
        self.P = P = int((W - lm - gap - cbgap - cbw - cbr - rm) / 2.0)
        self.height_px = H = int(16 * math.ceil((P + cap + bot + top) / 16.0))
        self.top = round(cap + top + (H - (P + cap + bot + top)) / 2.0)
        self.x1, self.x2 = round(lm), round(lm) + P + round(gap)
        self.cb = (self.x2 + P + round(cbgap), max(4, round(cbw)))
        self._s, self._cap_y = s, round(0.5 * cap)
        self.font, self.small, self.caption_font = _font(12.5 * s), _font(0.9 * 12.5 * s), _font(1.1 * 12.5 * s)
        self.disks = _Disks(P, params.L, params.sigma)
        self.background = self._draw_background()
        self._palette = _palette()
        self._arrows = None
        title_top = self.top - 3 * s - 1 - self.font.getmetrics()[0]       # the time label's box ends above it
        self._time_box = (self.x1, 0, self.x1 + int(W * 0.3), max(self._cap_y + 1, min(2 * self._cap_y, int(title_top))))
        self._time_image = Image.new("RGB", (self._time_box[2] - self._time_box[0], self._time_box[3]), "white")

    shape = property(lambda self: (self.height_px, self.width_px, 3), doc="(H, W, 3) of the frames")

    def pixel_of(self, panel: str, x, y):
        """Image (row, col) of data point(s) (x, y), in sigma, in the ``"particles"`` or ``"field"`` panel."""
        if panel not in ("particles", "field"):
            raise ValueError(f"panel must be 'particles' or 'field', got {panel!r}")
        k = self.P / self.params.L
        col = np.floor(np.asarray(x, float) * k).astype(int) % self.P + (self.x1 if panel == "particles" else self.x2)
        row = self.top + self.P - 1 - np.floor(np.asarray(y, float) * k).astype(int) % self.P
        return (int(row), int(col)) if np.ndim(x) == 0 else (row, col)

    # ------------------------------------------------------------------ once per parameter set
    def _draw_background(self) -> np.ndarray:
        W, H, P, s, p = self.width_px, self.height_px, self.P, self._s, self.params
        im = Image.new("RGB", (W, H), "white")
        d = ImageDraw.Draw(im)
        y0, tick, L = self.top, max(2, round(3 * s)), p.L
        for x0, title in ((self.x1, "particles"), (self.x2, "velocity field")):
            d.rectangle([x0 - 1, y0 - 1, x0 + P, y0 + P], outline=INK)
            _text(d, (x0 + P / 2, y0 - 3 * s - 1), title, self.font, "mb")
            for v in (0.0, L / 2, L):
                px = x0 + min(int(v / L * P), P)
                py = y0 + P - min(int(v / L * P), P)
                d.line([px, y0 + P, px, y0 + P + tick], fill=INK)
                _text(d, (px, y0 + P + tick + 1), _label(v), self.small, "ma")
                d.line([x0 - 1 - tick, py, x0 - 1, py], fill=INK)
                _text(d, (x0 - tick - 3, py), _label(v), self.small, "rm")
        cx, cw = self.cb
        ramp = self.lut[np.linspace(255, 0, P).astype(int)]
        im.paste(Image.fromarray(np.repeat(ramp[:, None, :], cw, axis=1)), (cx, y0))
        d.rectangle([cx - 1, y0 - 1, cx + cw, y0 + P], outline=INK)
        for v in _nice_ticks(0.0, self.speed_max, 5):
            py = y0 + P - round(v / self.speed_max * P)
            d.line([cx + cw, py, cx + cw + tick, py], fill=INK)
            _text(d, (cx + cw + tick + 2, py), _label(v), self.small, "lm")
        lab = Image.new("RGB", (int(self.font.getlength("|<v>|")) + 4, self.font.size + 6), "white")
        ImageDraw.Draw(lab).text((2, 1), "|<v>|", font=self.font, fill=INK)
        lab = lab.rotate(90, expand=True)
        im.paste(lab, (min(W - lab.width, cx + cw + int(34 * s)), y0 + (P - lab.height) // 2))
        _text(d, (W - (50 + 6) * s, self._cap_y), f"V_0 = {p.V0:g}    a_y/a_x = {p.friction_ratio:g}    "
              f"L = {p.L:g}    N = {p.N}", self.caption_font, "rm")
        return np.asarray(im).copy()

    # ------------------------------------------------------------------ per frame
    def render(self, snapshot) -> np.ndarray:
        """The frame of ``snapshot`` (its L and N those of ``params``), a new (H, W, 3) uint8 array."""
        p = self.params
        if not hasattr(snapshot, "positions") or not math.isclose(float(snapshot.L), p.L, rel_tol=1e-9) \
                or len(snapshot.species) != p.N:
            raise ValueError(f"snapshot must be a warplane.Snapshot of L = {p.L:g}, N = {p.N}")
        H, W = self.height_px, self.width_px
        buf = np.empty(H * W * 3 + 3, np.uint8)               # the frame and one pixel for the arrows' trash
        img = buf[:H * W * 3].reshape(H, W, 3)
        np.copyto(img, self.background)
        P, y0 = self.P, self.top
        lv = self.disks.levels(np.asarray(snapshot.positions, dtype=np.float64), np.asarray(snapshot.species) > 0)
        code = lv[0]                                       # palette entry (blue * LEVELS + edge) * LEVELS + white
        for k in (1, 2):
            code *= _LEVELS
            code += lv[k]
        np.take(self._palette, code[::-1], axis=0, out=img[y0:y0 + P, self.x1:self.x1 + P], mode="clip")
        self._draw_field(buf.reshape(-1, 3), velocity_field(snapshot, cell_size=self.cell_size))
        self._draw_time(img, float(getattr(snapshot, "time", 0.0)))
        return img

    def _draw_field(self, pixels: np.ndarray, field) -> None:
        """Arrows into ``pixels``, the frame's (H * W + 1, 3) pixels (the last one the empty cells'
        arrows' sample points)."""
        n = field.u.shape[0]
        P, W = self.P, self.width_px
        if self._arrows is None or self._arrows.n != n:
            self._arrows = _Arrows(P / n, n, self.top * W + self.x2, P, W, self.height_px)
        a = self._arrows
        u, v = field.u.reshape(-1), field.v.reshape(-1)
        sp = np.hypot(u, v)
        empty = (np.asarray(field.count).reshape(-1) == 0) | (sp == 0)
        inv = 1.0 / np.where(empty, 1.0, sp)
        flat = a.pixels(u * inv, v * inv, empty)
        shade = np.clip((sp * (255.0 / self.speed_max)).astype(np.intp), 0, 255)
        a.colours[:] = self.lut[shade][:, None, :]
        pixels[flat.reshape(-1)] = a.colours.reshape(-1, 3)

    def _draw_time(self, img: np.ndarray, t: float) -> None:
        lab = self._time_image
        lab.paste((255, 255, 255), (0, 0, lab.width, lab.height))
        _text(ImageDraw.Draw(lab), (0, self._cap_y), f"t = {t:.2f}", self.caption_font, "lm")
        x0, y0, x1, y1 = self._time_box
        img[y0:y1, x0:x1] = np.asarray(lab)


class RasterStrips:
    """Phi(t) and u_d(t) side by side, ``draw(t, phi, ud, limits)`` -> (H, W, 3) uint8.

    ``limits`` = (t0, t1, u_low, u_high): the time axis of both and the u_d axis (Phi runs 0 .. 1); the
    axes, ticks and labels are drawn again only when they change.
    """

    COLOURS = ((0x1F, 0x4F, 0xD1), (0xC0, 0x39, 0x2B))

    def __init__(self, width_px: int = 768, height_px: int = 150):
        W, H = self.width_px, self.height_px = int(width_px), int(height_px)
        s = W / 768.0
        self.font, self.small = _font(8.0 * s * 100 / 72), _font(0.85 * 8.0 * s * 100 / 72)
        aw = 0.92 * W / 2.18
        left = [0.07 * W, 0.07 * W + 1.18 * aw]
        self.boxes = [(round(x), round(0.14 * H), round(x + aw), round(0.72 * H)) for x in left]
        self.line_width = max(1, round(1.4 * s))
        self._limits = self._background = None

    def _draw_background(self, limits) -> Image.Image:
        t0, t1, u0, u1 = limits
        im = Image.new("RGB", (self.width_px, self.height_px), "white")
        d = ImageDraw.Draw(im)
        tick = 2
        for (x0, y0, x1, y1), title, (lo, hi) in zip(self.boxes, ("Φ(t)", "u_d(t)"), ((0.0, 1.0), (u0, u1))):
            for v in _nice_ticks(t0, t1, 5):
                px = x0 + (v - t0) / (t1 - t0) * (x1 - x0)
                d.line([px, y0, px, y1], fill=GRID)
                d.line([px, y1, px, y1 + tick], fill=INK)
                _text(d, (px, y1 + tick + 1), _label(v), self.small, "ma")
            for v in _nice_ticks(lo, hi, 4):
                py = y1 - (v - lo) / (hi - lo) * (y1 - y0)
                d.line([x0, py, x1, py], fill=GRID)
                d.line([x0 - tick, py, x0, py], fill=INK)
                _text(d, (x0 - tick - 2, py), _label(v), self.small, "rm")
            d.rectangle([x0, y0, x1, y1], outline=INK)
            _text(d, ((x0 + x1) / 2, y0 - 2), title, self.font, "mb")
            _text(d, ((x0 + x1) / 2, y1 + tick + 2 + self.small.size), "t", self.font, "ma")
        return im

    def draw(self, t: np.ndarray, phi: np.ndarray, ud: np.ndarray, limits) -> np.ndarray:
        if limits != self._limits:
            self._background = self._draw_background(limits)
            self._limits = limits
        t0, t1, u0, u1 = limits
        im = self._background.copy()
        d = ImageDraw.Draw(im)
        boxes = self.boxes if len(t) else []
        for (x0, y0, x1, y1), y, (lo, hi), colour in zip(boxes, (phi, ud), ((0.0, 1.0), (u0, u1)), self.COLOURS):
            px = x0 + (t - t0) * ((x1 - x0) / (t1 - t0))
            py = y1 - (np.clip(y, lo, hi) - lo) * ((y1 - y0) / (hi - lo))
            good = np.isfinite(py)
            cuts = np.flatnonzero(np.diff(good.astype(np.int8)) != 0) + 1   # runs of finite values
            for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(t)]):
                if good[a] and b - a >= 2:
                    d.line(np.column_stack([px[a:b], py[a:b]]).ravel().tolist(), fill=colour, width=self.line_width)
                elif good[a]:
                    d.point((float(px[a]), float(py[a])), fill=colour)
        return np.asarray(im).copy()
