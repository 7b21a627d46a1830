"""Record the frames of the t = 10^4 movies of the Fig. 2 and Fig. 5 points (issue 16, item 6).

    python media/reproduction/run_movie_frames.py --out DIR [--device cuda:0] [--t-end 10000]
        [--frame-every 25] [--phi-every 1]

One Ensemble of the two points at the paper's size (L = 80, N = 6400, a_x = 1, seed 0, the CUDA
default float32): Fig. 2, V0 = 5, a_y/a_x = 0.2, and Fig. 5, V0 = 5, a_y/a_x = 0.5.  Seed 0 of each
is the run stored in ``results/fig2_point_ax_t10000`` and ``results/diagram_t10000`` (a replica
follows its system's trajectory run alone, so the frames are those runs' frames; the script
checks its Phi against them afterwards, in make_movies_t10000.py).  Every ``frame_every`` time
units a frame: positions quantised to L / 65536 (uint16, 0.0012 sigma) and velocities as float16,
enough for a 1280-px movie frame, small enough to travel; Phi, Phi_y and u_d every ``phi_every``.
Writes DIR/<name>_pos.npz, DIR/<name>_vel.npz (name: fig2, fig5) and DIR/movie_frames.json.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane._warp import device_name  # noqa: E402

POINTS = {"fig2": (5.0, 0.2), "fig5": (5.0, 0.5)}
SEED = 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--t-end", type=float, default=10000.0)
    ap.add_argument("--frame-every", type=float, default=25.0)
    ap.add_argument("--phi-every", type=float, default=1.0)
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    base = wl.Params(L=80.0)
    names = list(POINTS)
    params = [base.replace(V0=v, friction_ratio=r) for v, r in POINTS.values()]
    ens = wl.Ensemble(params, seeds=[SEED] * len(params), device=a.device)
    dt = base.dt
    frame_steps = int(round(a.frame_every / dt))
    phi_steps = int(round(a.phi_every / dt))
    end = int(round(a.t_end / dt))
    L = base.L
    pos = {n: [] for n in names}
    vel = {n: [] for n in names}
    frame_t, series = [], []

    def frame(e):
        frame_t.append(e.time)
        for r, n in enumerate(names):
            s = e.snapshot(r)
            pos[n].append(np.minimum(np.floor(s.positions / L * 65536.0), 65535).astype(np.uint16))
            vel[n].append(s.velocities.astype(np.float16))

    def phi(e):
        th = e.thermo()
        series.append([e.time] + [float(th[k][r]) for r in range(len(names))
                                  for k in ("order_parameter", "order_parameter_y", "drift_velocity")])

    t0 = time.perf_counter()
    frame(ens)
    phi(ens)
    ens.attach(frame, every=frame_steps)
    ens.attach(phi, every=phi_steps)
    ens.run(end)
    wall = time.perf_counter() - t0
    ser = np.array(series)
    for r, n in enumerate(names):
        np.savez_compressed(out / f"{n}_pos.npz", positions=np.stack(pos[n]), species=ens.snapshot(r).species,
                            time=np.array(frame_t), L=L)
        np.savez_compressed(out / f"{n}_vel.npz", velocities=np.stack(vel[n]), time=np.array(frame_t),
                            series_time=ser[:, 0], phi=ser[:, 1 + 3 * r], phi_y=ser[:, 2 + 3 * r],
                            drift_velocity=ser[:, 3 + 3 * r])
    meta = dict(points={n: dict(V0=p.V0, friction_ratio=p.friction_ratio, ax=p.ax, L=p.L, seed=SEED)
                        for n, p in zip(names, params)},
                device=a.device, card=device_name(ens.device),
                precision=ens.precision, t_end=a.t_end, frame_every=a.frame_every, phi_every=a.phi_every,
                frames=len(frame_t), wall_seconds=wall, step_path=ens.engine._step_path)
    (out / "movie_frames.json").write_text(json.dumps(meta, indent=1))
    print(json.dumps(meta))


if __name__ == "__main__":
    main()
