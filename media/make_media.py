"""Make the example movies in media/ on the CPU (see media/README.md for what each shows).

    python media/make_media.py                 # all movies
    python media/make_media.py lanes           # one or more of: lanes, buckling, lanes-L80, buckling-L80, spikes-L80

Each movie: a live run with ``MovieWriter.capture`` attached every ``every`` steps; Phi (eq. def-phi,
device reduction) is recorded at every frame and written next to the movie as a small CSV, and the
last frame as a PNG still.  lanes and buckling: small systems (L = 40, N = 1600), minutes each on a
laptop; lanes-L80, buckling-L80 and spikes-L80: the paper's L = 80 to t = 2500, about half an hour each.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import warplane as wl
from warplane.render import FrameRenderer, MovieWriter

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import palette_png  # noqa: E402

MOVIES = {
    # name: (params, seed, steps, every, fps)
    "lanes": (wl.Params(L=40.0, V0=4.0, friction_ratio=1.0), 1, 300_000, 1_500, 15),
    "buckling": (wl.Params(L=40.0, V0=5.0, friction_ratio=0.2), 1, 300_000, 1_500, 15),
    # the paper's size (L = 80, N = 6400), to t = 2500: about half an hour each on one CPU core
    "lanes-L80": (wl.Params(L=80.0, V0=4.0, friction_ratio=1.0), 0, 2_500_000, 10_000, 25),
    "buckling-L80": (wl.Params(L=80.0, V0=5.0, friction_ratio=0.2), 0, 2_500_000, 10_000, 25),
    # the Fig. 5 point (V0 = 5, a_y/a_x = 0.5), where lanes break up and re-form; seed 2 is the GPU seed
    # with the most early break-ups (docs/reproduction.md, "Φ spikes (Fig. 5)"; a CPU run follows its own trajectory)
    "spikes-L80": (wl.Params(L=80.0, V0=5.0, friction_ratio=0.5), 2, 2_500_000, 10_000, 25),
}
WIDTH_PX = 640
CRF = 32
PRESET = "medium"   # slower than the default, smaller files


def make(name: str, crf: int = CRF) -> None:
    params, seed, steps, every, fps = MOVIES[name]
    sim = wl.Simulation(params, device="cpu", seed=seed)
    renderer = FrameRenderer(params, width_px=WIDTH_PX, speed_max=params.V0)
    rows = []

    def record(s):
        th = s.thermo()
        rows.append((s.step, s.time, th["order_parameter"], th["order_parameter_y"], th["drift_velocity"]))

    t0 = time.perf_counter()
    movie = MovieWriter(HERE / f"{name}.mp4", fps=fps, renderer=renderer, crf=crf, preset=PRESET,
                        progress=True, total=steps // every + 1)
    with movie:
        movie.capture(sim)
        record(sim)
        sim.attach(movie.capture, every=every)
        sim.attach(record, every=every)
        sim.run(steps)
    palette_png.save(renderer.render(sim.snapshot()), HERE / f"{name}-last.png")   # media/README.md, Size
    with open(HERE / f"{name}-phi.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["step", "time", "order_parameter", "order_parameter_y", "drift_velocity"])
        w.writerows([(a, f"{b:.3f}", f"{c:.4f}", f"{d:.4f}", f"{e:.4f}") for a, b, c, d, e in rows])
    size = (HERE / f"{name}.mp4").stat().st_size
    print(f"{name}: {movie.frames_written} frames, {size / 1e6:.2f} MB, t = {sim.time:g}, "
          f"Phi_end = {rows[-1][2]:.3f}, wall {time.perf_counter() - t0:.0f} s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(MOVIES), choices=list(MOVIES))
    ap.add_argument("--crf", type=int, default=CRF,
                    help=f"H.264 constant rate factor, 0-51 (default {CRF}; higher: smaller, coarser)")
    args = ap.parse_args(argv)
    if not 0 <= args.crf <= 51:
        ap.error(f"--crf must be in 0..51, got {args.crf}")
    for name in args.names:
        make(name, args.crf)


if __name__ == "__main__":
    main()
