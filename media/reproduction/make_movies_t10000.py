"""The t = 10^4 movies of the Fig. 2 and Fig. 5 points from recorded frames.

    python media/reproduction/make_movies_t10000.py FRAMES_DIR [--names fig2 fig5] [--width 1280]
        [--crf 30] [--max-mb 5] [--frame-stride 1] [--fps 25] [--preset slow] [--series-every 5]
        [--still-width 640] [--out media]

FRAMES_DIR: what ``run_movie_frames.py`` wrote (``<name>_pos.npz``, ``<name>_vel.npz``,
``movie_frames.json``).  Each movie: the paper's Fig. 2 panels (particles | coarse-grained velocity
field, ``warplane.render.FrameRenderer``) over a strip of Phi(t) for the whole run with a cursor at
the frame's time; written to OUT/<name>-L80-t10000.mp4 with Phi(t), Phi_y(t), u_d(t) beside it
(OUT/<name>-L80-t10000-phi.csv, every --series-every time units; the window mean below uses every
sample) and the last frame scaled down to ~--still-width px (OUT/<name>-L80-t10000-last.png).  Prints each
movie's size and the window mean of Phi over 5000 <= t <= 10^4 next to the stored sweep point of the
same run (seed 0: ``results/fig2_point_ax_t10000``, ``results/diagram_t10000``), which a replica of
the same system must reproduce, and next to the spread over the stored seeds of the arrest statistics
at the same point (``results/arrest_t10000``, 16 float32 and 4 float64 runs), against which a run
that is not stored (e.g. float64 on the CPU) is read.
"""

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane.render import FrameRenderer, MovieWriter  # noqa: E402
from stored import load_points  # noqa: E402

HERE = Path(__file__).resolve().parent
STORED = {"fig2": HERE / "results" / "fig2_point_ax_t10000", "fig5": HERE / "results" / "diagram_t10000"}
#: the 16 float32 and 4 float64 seeds of the arrest statistics at V0 = 5 (both movie points): the spread
#: a movie's window mean is read against when its own run is not stored (a CPU float64 run, say)
SEEDS = [HERE / "results" / "arrest_t10000" / "arrest_V5_t10000", HERE / "results" / "arrest_t10000" / "arrest_V5_t10000_f64"]
STRIP_PX = 160


def phi_strip(t, phi, width_px, t_end):
    """(image (STRIP_PX, width, 3) uint8, function time -> pixel column) of Phi(t) over the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dpi = 100
    fig = plt.figure(figsize=(width_px / dpi, STRIP_PX / dpi), dpi=dpi)
    ax = fig.add_axes([0.06, 0.28, 0.92, 0.62])
    ax.plot(t, phi, lw=0.6, color="#08306b")
    ax.set_xlim(0, t_end)
    ax.set_ylim(0, 1)
    ax.set_ylabel("Φ", rotation=0, labelpad=10)
    ax.set_xlabel("t", labelpad=1)
    ax.tick_params(labelsize=8)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    x0, x1 = ax.transData.transform([(0, 0), (t_end, 0)])[:, 0]
    y0, y1 = ax.transAxes.transform([(0, 0), (0, 1)])[:, 1]
    plt.close(fig)
    h = img.shape[0]
    rows = slice(int(h - y1), int(h - y0))
    return img, (lambda tt: int(round(x0 + (x1 - x0) * min(max(tt / t_end, 0.0), 1.0)))), rows


def thin(t: np.ndarray, every: float) -> np.ndarray:
    """Indices of the samples at multiples of ``every`` (all samples when ``every`` <= 0 or not above
    their spacing)."""
    if every <= 0 or len(t) < 2 or every <= float(np.min(np.diff(t))) * (1 + 1e-9):
        return np.arange(len(t))
    r = np.asarray(t) / every
    return np.flatnonzero(np.abs(r - np.round(r)) < 1e-6 * max(1.0, 1.0 / every))


def make(frames_dir: Path, name: str, width: int, crf: int, out: Path, max_mb: float = 5.0,
         series_every: float = 5.0, still_width: int = 640, frame_stride: int = 1, fps: float = 25.0,
         preset: str = "slow") -> dict:
    """Render one movie from every ``frame_stride``-th recorded frame (once, kept in memory) and encode
    it with a higher crf (3 at a time, at most 51) until it is at most ``max_mb`` megabytes.  The CSV
    beside it keeps Phi(t) every ``series_every`` time units, the still is the last frame scaled down
    to about ``still_width`` pixels (media/ stays lean)."""
    meta = json.loads((frames_dir / "movie_frames.json").read_text())
    pt = meta["points"][name]
    params = wl.Params(L=pt["L"], V0=pt["V0"], friction_ratio=pt["friction_ratio"], ax=pt["ax"])
    with np.load(frames_dir / f"{name}_pos.npz") as z:
        pos, species, times = z["positions"], z["species"], z["time"]
    with np.load(frames_dir / f"{name}_vel.npz") as z:
        vel = z["velocities"]
        st, phi, phi_y, ud = z["series_time"], z["phi"], z["phi_y"], z["drift_velocity"]
    L = params.L
    renderer = FrameRenderer(params, width_px=width, speed_max=params.V0)
    strip, column, rows = phi_strip(st, phi, width, meta["t_end"])
    picked = list(range(0, len(times), frame_stride))
    if picked[-1] != len(times) - 1:
        picked.append(len(times) - 1)                 # always end on the last frame
    images = []
    for k in picked:
        snap = wl.Snapshot((pos[k].astype(np.float64) + 0.5) * (L / 65536.0), vel[k].astype(np.float64),
                           species, L, float(times[k]))
        frame = renderer.render(snap)
        s = strip.copy()
        c = column(float(times[k]))
        s[rows, max(c - 1, 0):c + 1] = (214, 39, 40)
        images.append(np.concatenate([frame, s[:, :frame.shape[1]]], axis=0))
    path = out / f"{name}-L80-t10000.mp4"
    while True:
        with MovieWriter(path, fps=fps, renderer=renderer, crf=crf, preset=preset) as movie:
            for im in images:
                movie.append_frame(im)
        if path.stat().st_size / 1e6 <= max_mb or crf >= 51:
            break
        crf = min(51, crf + 3)
    last = images[-1]
    import imageio.v3 as iio

    if still_width and still_width < last.shape[1]:          # a lean still: block means of f x f pixels
        f = int(np.ceil(last.shape[1] / still_width))
        h, w_ = (last.shape[0] // f) * f, (last.shape[1] // f) * f
        still = last[:h, :w_].reshape(h // f, f, w_ // f, f, -1).mean(axis=(1, 3)).round().astype(np.uint8)
    else:
        still = last
    iio.imwrite(out / f"{name}-L80-t10000-last.png", still)
    keep = thin(st, series_every)
    with open(out / f"{name}-L80-t10000-phi.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "order_parameter", "order_parameter_y", "drift_velocity"])
        w.writerows([(f"{st[i]:.3f}", f"{phi[i]:.4f}", f"{phi_y[i]:.4f}", f"{ud[i]:.4f}") for i in keep])
    window = (st >= 5000.0) & (st <= 10000.0)
    res = dict(name=name, frames=len(images), frame_every=float(np.median(np.diff(times[picked]))) if len(picked) > 1 else None,
               fps=fps, megabytes=path.stat().st_size / 1e6, crf=crf, preset=preset, width_px=last.shape[1],
               phi_window_movie=float(phi[window].mean()) if window.any() else None)
    stored = STORED.get(name)
    if stored is not None and stored.exists():
        for r in load_points(stored):
            if (r["V0"], r["friction_ratio"], r["ax"], r["seed"]) == (pt["V0"], pt["friction_ratio"], pt["ax"], pt["seed"]) \
                    and r.get("precision") == meta["precision"]:
                res["phi_window_stored"] = r["order_parameter"]
    res["phi_window_seeds"] = seed_spread(pt)
    print(json.dumps(res))
    return res


def seed_spread(pt: dict) -> dict:
    """Per precision, the window means of Phi of the stored arrest-statistics runs at the movie's point
    (L = 80, t = 10^4, 5000 <= t <= 10^4): n, mean, sample standard deviation, range, phase counts."""
    out = {}
    for d in SEEDS:
        if not d.exists():
            continue
        for r in load_points(d):
            if (r["V0"], r["friction_ratio"], r["ax"], r["L"]) != (pt["V0"], pt["friction_ratio"], pt["ax"], pt["L"]):
                continue
            o = out.setdefault(r.get("precision", "?"), {"phi": [], "phases": {}})
            o["phi"].append(float(r["order_parameter"]))
            o["phases"][r["phase"]] = o["phases"].get(r["phase"], 0) + 1
    for o in out.values():
        v = np.array(o.pop("phi"))
        o.update(n=len(v), mean=float(v.mean()), sd=float(v.std(ddof=1)) if len(v) > 1 else None,
                 min=float(v.min()), max=float(v.max()))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("frames_dir")
    ap.add_argument("--names", nargs="*", default=["fig2", "fig5"])
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--crf", type=int, default=30)
    ap.add_argument("--max-mb", type=float, default=5.0, help="largest movie file (re-encoded with a higher crf)")
    ap.add_argument("--series-every", type=float, default=5.0,
                    help="time units between the CSV's samples (0: every recorded sample)")
    ap.add_argument("--still-width", type=int, default=640, help="width of the last-frame still (0: full size)")
    ap.add_argument("--frame-stride", type=int, default=1, help="use every STRIDE-th recorded frame (and the last)")
    ap.add_argument("--fps", type=float, default=25.0)
    ap.add_argument("--preset", default="slow", help="x264 preset")
    ap.add_argument("--out", default=str(HERE.parent))
    a = ap.parse_args(argv)
    if a.frame_stride < 1:
        ap.error(f"--frame-stride must be >= 1, got {a.frame_stride}")
    if not a.fps > 0:
        ap.error(f"--fps must be > 0, got {a.fps}")
    if a.series_every < 0:
        ap.error(f"--series-every must be >= 0, got {a.series_every}")
    if a.still_width < 0:
        ap.error(f"--still-width must be >= 0, got {a.still_width}")
    out = Path(a.out)
    return [make(Path(a.frames_dir), n, a.width, a.crf, out, a.max_mb, a.series_every, a.still_width,
                 a.frame_stride, a.fps, a.preset) for n in a.names]


if __name__ == "__main__":
    main()
