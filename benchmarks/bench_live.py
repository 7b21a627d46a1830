"""Frame rate of the live explorer (warplane.live): stepping and drawing measured apart, then together.

    python benchmarks/bench_live.py --out results.json [--L 40] [--device cpu] [--steps-per-frame 200]
                                    [--frames 40] [--width 768] [--seconds 5] [--backend raster]

    # on a GPU (needs numpy, matplotlib, Pillow and warp only: no ipywidgets, gsd or imageio)
    python benchmarks/bench_live.py --device cuda:0 --L 80 --steps-per-frame 1000 --out live_gpu_L80.json

At the Fig. 2 point (V0 = 5, a_y/a_x = 0.2, a_x = 1) after ``--warmup`` steps, it times

* **stepping**: one chunk of the model, ``Explorer.advance(1)`` with no listener (the steps, the
  last-good-state copy, the thermo read-out and the kept snapshot), ``--frames`` times;
* **drawing**: what the widget view does after a chunk (:meth:`warplane.live.ExplorerView.redraw`
  without a browser): the snapshot (the one the chunk kept), the Fig. 2 frame, the Phi / u_d strips and their JPEG encoding,
  ``--frames`` times, with ``--backend`` ``raster`` (numpy + Pillow, the explorer's) or ``matplotlib``
  (the movies' :class:`warplane.render.FrameRenderer`);
* **playing**: ``Explorer.play()`` with the drawing as its listener, frames counted over ``--seconds``
  of wall time (the frame rate a user sees, less the browser's decoding).

The results (with the machine, load average, versions) go as JSON to ``--out`` and are printed.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import warplane as wl
from warplane.live import Drawing, Explorer, encode_image


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def draw_once(ex: Explorer, drawing: Drawing) -> int:
    """The view's redraw without widgets; returns the bytes it would send."""
    p = ex.params
    ser = ex.series()
    frame = encode_image(drawing.frame(ex.snapshot(), p))
    strips = encode_image(drawing.strips(ser["time"], ser["order_parameter"], ser["drift_velocity"], V0=p.V0))
    return len(frame) + len(strips)


def summary(samples: list[float]) -> dict:
    return {"mean_s": statistics.fmean(samples), "median_s": statistics.median(samples),
            "min_s": min(samples), "max_s": max(samples), "n": len(samples)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="JSON file to write")
    ap.add_argument("--L", type=float, default=40.0, help="box side (density 1: N = L^2)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--steps-per-frame", type=int, default=200)
    ap.add_argument("--frames", type=int, default=40, help="chunks timed for stepping and for drawing")
    ap.add_argument("--width", type=int, default=768, help="picture width, px")
    ap.add_argument("--seconds", type=float, default=5.0, help="wall time of the playing measurement")
    ap.add_argument("--warmup", type=int, default=2000, help="steps run before timing")
    ap.add_argument("--backend", default="raster", choices=("raster", "matplotlib"), help="how the pictures are drawn")
    ap.add_argument("--compare", choices=("raster", "matplotlib"), default=None,
                    help="also time the drawing with this backend, on the same state (a baseline of the same run)")
    a = ap.parse_args(argv)

    load_start = os.getloadavg()
    p = wl.Params(L=a.L, V0=5.0, friction_ratio=0.2)
    sim = wl.Simulation(p, device=a.device, seed=0)
    sim.run(a.warmup)
    ex = Explorer(sim, steps_per_frame=a.steps_per_frame, movie_frames=50)
    drawing = Drawing(width_px=a.width, backend=a.backend)
    ex.advance(2)                      # list capacity, graphs, renderer built: not timed
    draw_once(ex, drawing)

    step_s = []
    for _ in range(a.frames):
        t0 = time.perf_counter()
        ex.advance(1)
        step_s.append(time.perf_counter() - t0)
    draw_s, nbytes = [], []
    for _ in range(a.frames):
        t0 = time.perf_counter()
        nbytes.append(draw_once(ex, drawing))
        draw_s.append(time.perf_counter() - t0)

    compared = None
    if a.compare:
        other = Drawing(width_px=a.width, backend=a.compare)
        draw_once(ex, other)
        cmp_s = []
        for _ in range(a.frames):
            t0 = time.perf_counter()
            draw_once(ex, other)
            cmp_s.append(time.perf_counter() - t0)
        compared = {"backend": a.compare, **summary(cmp_s)}

    frames = []
    ex.add_listener(lambda e: (draw_once(e, drawing), frames.append(time.perf_counter())))
    t0 = time.perf_counter()
    ex.play()
    time.sleep(a.seconds)
    ex.pause()
    wall = time.perf_counter() - t0
    played = len(frames)

    st, dr = summary(step_s), summary(draw_s)
    res = {
        "benchmark": "bench_live",
        "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"cpu": cpu_name(), "cores": os.cpu_count(), "load_average_at_start": load_start,
                    "load_average_at_end": os.getloadavg(),
                    "python": sys.version.split()[0], "platform": platform.platform()},
        "device": sim.device, "precision": sim.precision,
        "L": a.L, "N": p.N, "V0": p.V0, "friction_ratio": p.friction_ratio, "ax": p.ax,
        "steps_per_frame": a.steps_per_frame, "width_px": a.width, "backend": a.backend, "frames_timed": a.frames,
        "stepping": {**st, "steps_per_s": a.steps_per_frame / st["mean_s"], "frames_per_s": 1.0 / st["mean_s"]},
        "drawing": {**dr, "frames_per_s": 1.0 / dr["mean_s"], "bytes_per_frame": statistics.fmean(nbytes)},
        "drawing_compared": compared,
        "sequential_frames_per_s": 1.0 / (st["mean_s"] + dr["mean_s"]),
        "playing": {"frames": played, "wall_s": wall, "frames_per_s": played / wall,
                    "steps_per_s": played * a.steps_per_frame / wall},
        "target_frames_per_s": 10.0 if a.device == "cpu" else 30.0,
    }
    res["meets_target"] = res["playing"]["frames_per_s"] >= res["target_frames_per_s"]
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    vs = f" ({a.compare}: {1e3 * compared['mean_s']:.1f})" if compared else ""
    print(f"L = {a.L:g} (N = {p.N}) on {sim.device}, {a.steps_per_frame} steps/frame, {a.width} px ({a.backend}): "
          f"stepping {1e3 * st['mean_s']:.1f} ms/frame ({res['stepping']['steps_per_s']:,.0f} steps/s), "
          f"drawing {1e3 * dr['mean_s']:.1f} ms/frame{vs}, sequential {res['sequential_frames_per_s']:.1f} frames/s, "
          f"playing {res['playing']['frames_per_s']:.1f} frames/s (target {res['target_frames_per_s']:g}); "
          f"load average {load_start[0]:.2f} at the start, {os.getloadavg()[0]:.2f} at the end")
    return res


if __name__ == "__main__":
    main()
