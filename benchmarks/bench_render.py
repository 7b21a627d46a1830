"""Frame rendering and movie encoding speed of warplane.render (Fig. 2 frames -> H.264 MP4).

    python benchmarks/bench_render.py [--sizes 1600 6400] [--frames 60] [--width 1024]

For each N (density 1, L = sqrt(N)) a short run on the CPU provides ``frames`` snapshots (25 steps
apart, after 2000 steps; simulation time is not counted).  Then it times (1) FrameRenderer.render alone
and (2) render + MovieWriter to MP4 (libx264, default preset) including the final flush of the encoder,
and prints a table.  The machine's load average is printed too: other processes on a 2-core machine
slow both the renderer and ffmpeg.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import os
import platform
import tempfile
import time

import warplane as wl
from warplane.render import FrameRenderer, MovieWriter


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def snapshots(n: int, frames: int, seed: int = 0):
    L = math.sqrt(n)
    p = wl.Params(L=L, V0=5.0, friction_ratio=0.2)
    sim = wl.Simulation(p, device="cpu", seed=seed)
    sim.run(2000)
    out = []
    for _ in range(frames):
        sim.run(25)
        out.append(sim.snapshot())
    return p, out


def bench(n: int, frames: int, width: int, preset: str):
    p, snaps = snapshots(n, frames)
    r = FrameRenderer(p, width_px=width)
    r.render(snaps[0])                                     # build + first frame, not timed
    t0 = time.perf_counter()
    for s in snaps:
        r.render(s)
    render_s = (time.perf_counter() - t0) / len(snaps)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bench.mp4")
        r2 = FrameRenderer(p, width_px=width)
        r2.render(snaps[0])
        t0 = time.perf_counter()
        with MovieWriter(path, fps=20, renderer=r2, preset=preset) as movie:
            for s in snaps:
                movie.write(s)
        movie_s = (time.perf_counter() - t0) / len(snaps)
        size = os.path.getsize(path)
    return dict(N=n, frames=len(snaps), size=r.shape, render_s=render_s, movie_s=movie_s,
                kb_per_frame=size / 1024 / len(snaps))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1600, 6400])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--preset", default="superfast")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    rows = [bench(n, args.frames, args.width, args.preset) for n in args.sizes]
    load1 = os.getloadavg()[0]
    print(f"# warplane.render benchmark  {_dt.datetime.now().isoformat(timespec='seconds')}")
    print(f"# CPU: {cpu_name()} ({os.cpu_count()} logical cores), load average (1 min) "
          f"{load0:.2f} at start, {load1:.2f} at end")
    print(f"# frame {rows[0]['size'][1]}x{rows[0]['size'][0]} px, MP4 libx264 preset {args.preset}, crf 23")
    print(f"{'N':>7} {'frames':>6} {'render s/frame':>15} {'render fps':>11} "
          f"{'+MP4 s/frame':>13} {'+MP4 fps':>9} {'kB/frame':>9}  device")
    for r in rows:
        print(f"{r['N']:>7} {r['frames']:>6} {r['render_s']:>15.4f} {1 / r['render_s']:>11.1f} "
              f"{r['movie_s']:>13.4f} {1 / r['movie_s']:>9.1f} {r['kb_per_frame']:>9.1f}  CPU")


if __name__ == "__main__":
    main()
