"""The paper's other plots as matplotlib Figures (Figs. 3-6) and :func:`save_figure` (PNG / PDF, atomic).

Every quantity drawn is computed by :mod:`warplane.analysis` (velocity field, strip profiles,
order parameter, C_yy); these functions only lay them out.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..analysis import order_parameter_series, velocity_field
from ..io.atomic import atomic_write
from ..params import Params
from ._checks import check_params_snapshot, positive_number
from ._panels import BACKGROUND, FieldArtist, ParticleArtist

__all__ = ["figure_lanes", "figure_order_parameter", "figure_correlation", "figure_phase_diagram",
           "save_figure", "PHI_BINS", "PHASE_MARKERS"]

#: the paper's Fig. 4 bins of Phi and their symbols (marker, face colour)
PHI_BINS = ((0.0, 0.25), (0.25, 0.5), (0.5, 0.75), (0.75, 1.0))
_BIN_STYLE = (dict(marker="o", facecolor="white", edgecolor="black"),
              dict(marker="^", facecolor="#9ecae1", edgecolor="black"),
              dict(marker="s", facecolor="#3182bd", edgecolor="black"),
              dict(marker="o", facecolor="#08306b", edgecolor="black"))
#: markers of the non-flow states in the phase diagram
PHASE_MARKERS = {"no-flow": dict(marker="D", facecolor="none", edgecolor="#d62728"),
                 "jammed": dict(marker="x", facecolor="#d62728", edgecolor="#d62728")}
PHASES = ("flow", "no-flow", "jammed")


def _caption(params: Params | None, L: float, N: int) -> str:
    if params is None:
        return rf"$L$ = {L:g}, $N$ = {N}"
    return (rf"$V_0$ = {params.V0:g}, $a_y/a_x$ = {params.friction_ratio:g}, $L$ = {params.L:g}, "
            rf"$N$ = {params.N}")


def _square_box(ax, L: float) -> None:
    ax.set_xlim(0.0, L)
    ax.set_ylim(0.0, L)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x/\sigma$")
    ax.set_ylabel(r"$y/\sigma$")


# ---------------------------------------------------------------------------------------------- Fig. 3
def figure_lanes(snapshot, profiles, params: Params | None = None, cell_size: float = 2.0,
                 speed_max: float | None = None, cmap: str = "viridis", width_in: float = 7.0) -> Figure:
    """The paper's Fig. 3: (a) snapshot and velocity field, (b) rho_A and T_A against y, <u> against y.

    The velocity field is :func:`warplane.analysis.velocity_field` of ``snapshot``.  The discs are
    rasterized in vector outputs (PDF), everything else stays vector.

    Parameters
    ----------
    snapshot : Snapshot
        The configuration of panel (a); its L and N must match ``params`` when given.
    profiles : Profiles
        A :class:`warplane.analysis.Profiles` (attributes ``y``, ``density``, ``temperature``,
        ``mean_u``; T_A of eq. (T-def)) for panel (b).
    params : Params or None, default None
        Gives sigma (disc diameter), the caption and the default colour scale (0 .. V0).  None:
        sigma = 1, the caption shows L and N.
    cell_size : float, default 2.0
        Coarse-graining cell of the velocity field, in sigma, in (0, L].
    speed_max : float or None, default None
        Top of the colour scale of ``|<v>|``, in sqrt(epsilon / m); > 0.  None: V0 from ``params``
        (when > 0), else the field's maximum speed.
    cmap : str, default "viridis"
        Matplotlib colormap name for the arrow colours.
    width_in : float, default 7.0
        Figure width in inches; > 0 (the height follows).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if params is not None and not isinstance(params, Params):
        raise ValueError(f"params must be a warplane.Params or None, got {type(params).__name__}")
    if not hasattr(snapshot, "positions"):
        raise ValueError(f"snapshot must be a warplane.Snapshot, got {type(snapshot).__name__}")
    check_params_snapshot(params, snapshot)
    for attr in ("y", "density", "temperature", "mean_u"):
        if not hasattr(profiles, attr):
            raise ValueError(f"profiles must be a warplane.analysis.Profiles (needs .{attr})")
    width_in = positive_number("width_in", width_in)
    speed_max = positive_number("speed_max", speed_max, allow_none=True)
    L, N = float(snapshot.L), len(snapshot.species)
    field = velocity_field(snapshot, cell_size=cell_size)
    sigma = params.sigma if params is not None else 1.0

    fig = Figure(figsize=(width_in, 0.8 * width_in), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[1.0, 0.6])
    ax_p, ax_f = top.subplots(1, 2)
    ax_rt, ax_u = bottom.subplots(1, 2)
    ticks = [0.0, L / 4, L / 2, 3 * L / 4, L]
    for ax in (ax_p, ax_f):
        _square_box(ax, L)
        ax.set_xticks(ticks)
        ax.set_yticks(ticks)
    ax_p.set_facecolor(BACKGROUND)
    parts = ParticleArtist(ax_p, sigma, edge=0.08 * sigma, vertices=24, rasterized=True)
    parts.update(snapshot.positions, snapshot.species, L)
    vmax = speed_max if speed_max is not None else (
        params.V0 if params is not None and params.V0 > 0 else float(np.max(field.speed)) or 1.0)
    norm = Normalize(0.0, vmax)
    q = FieldArtist(ax_f, field, norm, cmap).quiver
    cb = top.colorbar(q, ax=ax_f, fraction=0.05, pad=0.03)
    cb.set_label(r"$|\langle \mathbf{v} \rangle|$")
    ax_p.set_title(f"(a)  t = {float(getattr(snapshot, 'time', 0.0)):g}", loc="left", fontsize="medium")

    y = np.asarray(profiles.y)
    ax_rt.plot(y, profiles.density, "-", color="k", lw=1.0, label=r"$\rho_A$")
    ax_rt.plot(y, profiles.temperature, "--", color="#d62728", lw=1.0, label=r"$T_A$")
    ax_rt.set_xlabel(r"$y/\sigma$")
    ax_rt.set_ylabel(r"$\rho_A\sigma^2,\ T_A/\epsilon$")
    ax_rt.legend(frameon=False, fontsize="small", loc="upper right")
    ax_rt.set_title("(b)", loc="left", fontsize="medium")
    ax_rt.set_ylim(bottom=0.0)
    ax_u.plot(y, profiles.mean_u, "-", color="#1f4fd1", lw=1.0)
    ax_u.axhline(0.0, color="0.75", lw=0.6, zorder=0)
    ax_u.set_xlabel(r"$y/\sigma$")
    ax_u.set_ylabel(r"$\overline{\langle u \rangle}$")
    for ax in (ax_rt, ax_u):
        ax.set_xlim(0.0, L)
        ax.set_xticks(ticks)
    fig.suptitle(_caption(params, L, N), fontsize="medium")
    return fig


# ---------------------------------------------------------------------------------------------- Fig. 5
def figure_order_parameter(time, phi=None, params: Params | None = None, labels=None,
                           width_in: float = 6.0) -> Figure:
    """The paper's Fig. 5: Phi (eq. (def-phi)) against time.

    Guides at the Fig. 4 bin edges 0.25, 0.5, 0.75.

    Parameters
    ----------
    time : array_like, Recorder or Mapping
        Shape (n,). Non-empty sample times, in sqrt(m sigma^2 / epsilon); or, with ``phi`` None, a
        :class:`warplane.analysis.Recorder` (or a mapping with "time" and "order_parameter").
    phi : array_like or None, default None
        Shape (n,) or (k, n). Phi at those times, k curves; values in [0, 1] (NaN allowed).  None: read from ``time``.
    params : Params or None, default None
        Gives the title (V0, a_y/a_x, L, N); None: no title.
    labels : sequence of str or None, default None
        Legend names, one per curve; None: no legend.
    width_in : float, default 6.0
        Figure width in inches; > 0 (the height follows).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if phi is None:
        time, phi = order_parameter_series(time)
    t = np.asarray(time, dtype=np.float64)
    p = np.asarray(phi, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"time must be a non-empty 1-D array, got shape {t.shape}")
    if p.ndim == 1:
        p = p[None]
    if p.ndim != 2 or p.shape[1] != t.size:
        raise ValueError(f"phi must have shape ({t.size},) or (k, {t.size}) like time, got {np.shape(phi)}")
    finite = p[np.isfinite(p)]
    if finite.size and (finite.min() < -1e-9 or finite.max() > 1 + 1e-9):
        raise ValueError("phi must lie in [0, 1] (eq. def-phi)")
    if labels is not None:
        labels = [str(x) for x in labels]
        if len(labels) != p.shape[0]:
            raise ValueError(f"labels must name each of the {p.shape[0]} curves, got {len(labels)}")
    if params is not None and not isinstance(params, Params):
        raise ValueError(f"params must be a warplane.Params or None, got {type(params).__name__}")
    width_in = positive_number("width_in", width_in)
    fig = Figure(figsize=(width_in, 0.42 * width_in), layout="constrained")
    ax = fig.add_subplot()
    for level in (0.25, 0.5, 0.75):
        ax.axhline(level, color="0.85", lw=0.6, zorder=0)
    for k, row in enumerate(p):
        ax.plot(t, row, lw=0.9, label=None if labels is None else labels[k])
    ax.set_ylim(0.0, 1.0)
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1)
    ax.set_xlabel(r"$t\ /\ \sqrt{m\sigma^2/\epsilon}$")
    ax.set_ylabel(r"$\Phi$")
    if labels is not None:
        ax.legend(frameon=False, fontsize="small")
    if params is not None:
        ax.set_title(_caption(params, params.L, params.N), fontsize="medium")
    return fig


# ---------------------------------------------------------------------------------------------- Fig. 6
def figure_correlation(corr, title: str | None = None, width_in: float = 5.5) -> Figure:
    """The paper's Fig. 6: C_yy(x, 0) (red, solid) and C_yy(0, y) (green, dashed), 2D map as an inset.

    The first zero crossings x_c, y_c are marked when they exist.

    Parameters
    ----------
    corr : VelocityCorrelation
        A :class:`warplane.analysis.VelocityCorrelation` (eq. (correlation)) with frames accumulated.
    title : str or None, default None
        Axes title; None or "": none.
    width_in : float, default 5.5
        Figure width in inches; > 0 (the height follows).

    Returns
    -------
    matplotlib.figure.Figure
    """
    for attr in ("lags", "along_x", "along_y", "map", "x", "y"):
        if not hasattr(type(corr), attr):
            raise ValueError(f"corr must be a warplane.analysis.VelocityCorrelation (needs .{attr})")
    if getattr(corr, "n_frames", 1) == 0:
        raise ValueError("corr holds no correlation yet (accumulate frames first)")
    try:
        lags, cx, cy = np.asarray(corr.lags), np.asarray(corr.along_x), np.asarray(corr.along_y)
        cmap2d, gx, gy = np.asarray(corr.map), np.asarray(corr.x), np.asarray(corr.y)
    except (RuntimeError, ValueError, TypeError) as e:
        raise ValueError(f"corr holds no correlation yet: {e}") from None
    width_in = positive_number("width_in", width_in)
    fig = Figure(figsize=(width_in, 0.72 * width_in), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(lags, cx, "r-", lw=1.2, label=r"$C_{yy}(x, y=0)$")
    ax.plot(lags, cy, "g--", lw=1.2, label=r"$C_{yy}(x=0, y)$")
    ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    for name, value, style in (("x_c", getattr(corr, "first_zero_x", math.nan), "r:"),
                               ("y_c", getattr(corr, "first_zero_y", math.nan), "g:")):
        if value is not None and math.isfinite(value):
            ax.axvline(value, color=style[0], ls=":", lw=0.8)
            ax.annotate(rf"${name} \approx {value:.3g}$", (value, 0.02), xycoords=("data", "axes fraction"),
                        xytext=(3, 0), textcoords="offset points", color=style[0], fontsize="small")
    ax.set_xlim(0.0, lags[-1])
    ax.set_xlabel(r"$x/\sigma,\ \ y/\sigma$")
    ax.set_ylabel(r"$C_{yy}$")
    ax.legend(frameon=False, loc="upper right", fontsize="small")
    ins = ax.inset_axes([0.42, 0.34, 0.3, 0.44])
    h = 0.5 * (gx[1] - gx[0]) if gx.size > 1 else 0.5
    im = ins.imshow(cmap2d, origin="lower", cmap="RdBu_r", vmin=-1.0, vmax=1.0, interpolation="nearest",
                    extent=(gx[0] - h, gx[-1] + h, gy[0] - h, gy[-1] + h))
    ins.set_xlabel(r"$x$", fontsize="x-small", labelpad=0)
    ins.set_ylabel(r"$y$", fontsize="x-small", labelpad=0)
    ins.tick_params(labelsize="xx-small", length=2, pad=1)
    ins.locator_params(nbins=3)
    cb = fig.colorbar(im, cax=ax.inset_axes([0.735, 0.34, 0.018, 0.44]), ticks=[-1, 0, 1])
    cb.ax.tick_params(labelsize="xx-small", length=2)
    if title:
        ax.set_title(str(title), fontsize="medium")
    return fig


# ---------------------------------------------------------------------------------------------- Fig. 4
def figure_phase_diagram(V0, friction_ratio, phi, phase=None, title: str | None = None,
                         width_in: float = 5.0) -> Figure:
    """The paper's Fig. 4: state points on the (V0, a_y/a_x) plane, Phi in four bins with four symbols.

    Bins: [0, .25), [.25, .5), [.5, .75), [.75, 1].  The two non-flow states get their own markers
    whatever their Phi.

    Parameters
    ----------
    V0 : array_like
        Shape (n,). Drive speed of each state point, in sqrt(epsilon / m); finite, >= 0; n >= 1.
    friction_ratio : array_like
        Shape (n,). a_y / a_x of each state point; finite, >= 0.
    phi : array_like
        Shape (n,). Time-averaged Phi (eq. (def-phi)) of each state point, in [0, 1] at the flowing points
        (NaN allowed at the non-flow ones).
    phase : array_like of str or None, default None
        Shape (n,). Per-point labels "flow", "no-flow" (no macroscopic flow, the randomly mixed initial state
        kept) or "jammed" (segregated, interface perpendicular to the drive); None: all "flow".
    title : str or None, default None
        Axes title; None or "": none.
    width_in : float, default 5.0
        Figure width in inches; > 0 (the height follows).

    Returns
    -------
    matplotlib.figure.Figure
    """
    v0 = np.asarray(V0, dtype=np.float64).ravel()
    fr = np.asarray(friction_ratio, dtype=np.float64).ravel()
    p = np.asarray(phi, dtype=np.float64).ravel()
    n = v0.size
    if n == 0:
        raise ValueError("V0 must hold at least one state point")
    for name, a in (("friction_ratio", fr), ("phi", p)):
        if a.size != n:
            raise ValueError(f"{name} must have one value per state point ({n}), got {a.size}")
    if phase is None:
        ph = np.array(["flow"] * n)
    else:
        ph = np.asarray(phase, dtype=str).ravel()
        if ph.size != n:
            raise ValueError(f"phase must have one label per state point ({n}), got {ph.size}")
        bad = sorted(set(ph) - set(PHASES))
        if bad:
            raise ValueError(f"phase labels must be one of {PHASES}, got {bad}")
    if not (np.all(np.isfinite(v0)) and np.all(v0 >= 0)):
        raise ValueError("V0 must be finite and >= 0")
    if not (np.all(np.isfinite(fr)) and np.all(fr >= 0)):
        raise ValueError("friction_ratio must be finite and >= 0")
    flow = ph == "flow"
    pf = p[flow]
    if not np.all(np.isfinite(pf)) or np.any(pf < 0) or np.any(pf > 1):
        raise ValueError("phi must lie in [0, 1] at the flowing state points")
    width_in = positive_number("width_in", width_in)

    fig = Figure(figsize=(width_in, 0.85 * width_in), layout="constrained")
    ax = fig.add_subplot()
    which = np.digitize(p, [0.25, 0.5, 0.75])        # 0..3; Phi = 1 is in the last bin
    handles = []
    for k, ((lo, hi), style) in enumerate(zip(PHI_BINS, _BIN_STYLE)):
        sel = flow & (which == k)
        label = rf"${lo:.2f} \leq \Phi < {hi:.2f}$" if k < 3 else rf"${lo:.2f} \leq \Phi \leq {hi:.2f}$"
        ax.scatter(v0[sel], fr[sel], s=42, marker=style["marker"], facecolors=style["facecolor"],
                   edgecolors=style["edgecolor"], linewidths=0.8, zorder=3)
        handles.append(Line2D([], [], ls="", marker=style["marker"], markerfacecolor=style["facecolor"],
                              markeredgecolor=style["edgecolor"], markersize=7, label=label))
    names = {"no-flow": "no flow (mixed)", "jammed": "jammed"}
    for name, style in PHASE_MARKERS.items():
        sel = ph == name
        if style["marker"] == "x":     # an unfilled marker: its colour is the face colour
            kw = dict(c=[style["edgecolor"]] * int(sel.sum()))
        else:
            kw = dict(facecolors=style["facecolor"], edgecolors=style["edgecolor"])
        ax.scatter(v0[sel], fr[sel], s=48, marker=style["marker"], linewidths=1.2, zorder=4, **kw)
        handles.append(Line2D([], [], ls="", marker=style["marker"], markerfacecolor=style["facecolor"],
                              markeredgecolor=style["edgecolor"], markeredgewidth=1.2, markersize=7,
                              label=names[name]))
    ax.set_xlabel(r"$V_0\ /\ \sqrt{\epsilon/m}$")
    ax.set_ylabel(r"$a_y/a_x$")
    pad_v = 0.06 * (np.ptp(v0) or 1.0)
    pad_f = 0.06 * (np.ptp(fr) or 1.0)
    ax.set_xlim(v0.min() - pad_v, v0.max() + pad_v)
    ax.set_ylim(max(fr.min() - pad_f, -pad_f), fr.max() + pad_f)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False,
              fontsize="small", borderaxespad=0.0)
    if title:
        ax.set_title(str(title), fontsize="medium")
    return fig


# ---------------------------------------------------------------------------------------------- saving
_FORMATS = {".png": "png", ".pdf": "pdf"}


def save_figure(fig: Figure, path, dpi: float = 200.0) -> Path:
    """Write ``fig`` to ``path`` (PNG or PDF by suffix) atomically: temporary file, then rename.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to save.
    path : str or os.PathLike
        Target file ending in .png or .pdf, in an existing directory.
    dpi : float, default 200.0
        Resolution of the raster output (and of rasterized parts of a PDF); > 0.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    if not isinstance(fig, Figure):
        raise ValueError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    path = Path(path)
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(f"path must end in .png or .pdf, got {str(path)!r}")
    if str(path.parent) and not path.parent.is_dir():
        raise ValueError(f"path: directory {str(path.parent)!r} does not exist")
    dpi = positive_number("dpi", dpi)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)
    return path

