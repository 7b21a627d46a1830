"""Record the frames of the t = 10^4 movies of the Fig. 2 and Fig. 5 points.

    python media/reproduction/run_movie_frames.py --out DIR [--device cuda:0] [--t-end 10000]
        [--frame-every 25] [--phi-every 1] [--points fig2 fig5] [--precision P]
        [--checkpoint-every T]

One Ensemble of the points at the paper's size (L = 80, N = 6400, a_x = 1, seed 0): Fig. 2, V0 = 5,
a_y/a_x = 0.2, and Fig. 5, V0 = 5, a_y/a_x = 0.5 (``--points`` picks some of them, e.g. one point
per process on a CPU, each with its own --out).  On CUDA in float32 (the device default), seed 0 of
each is the run stored in ``results/fig2_point_ax_t10000`` and ``results/diagram_t10000`` (a replica
follows its system's trajectory run alone, so the frames are those runs' frames;
make_movies_t10000.py compares the window mean of Phi with them).  On the CPU (float64 by default)
the run is another realisation of the same state point.  Every ``frame_every`` time units a frame:
positions quantised to L / 65536 (uint16, 0.0012 sigma) and velocities as float16, enough for a
1280-px movie frame, small enough to travel; Phi, Phi_y and u_d every ``phi_every``.  With
``--checkpoint-every T`` the run saves its exact state with the frames and series so far to
DIR/movie.ckpt.npz every T time units (atomically), and the same command continues from there bit
for bit after an interruption.  Writes DIR/<name>_pos.npz, DIR/<name>_vel.npz and
DIR/movie_frames.json.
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
from warplane.io.atomic import atomic_write  # noqa: E402

POINTS = {"fig2": (5.0, 0.2), "fig5": (5.0, 0.5)}
SEED = 0


def _checkpoint(ens, path, frame_t, pos, vel, series, names):
    """The run's exact state with the frames and series so far, written atomically."""
    from warplane.io.checkpoint import save_checkpoint

    arrays = dict(frame_time=np.array(frame_t), series=np.array(series))
    for n in names:
        arrays[f"{n}_pos"] = np.stack(pos[n])
        arrays[f"{n}_vel"] = np.stack(vel[n])
    save_checkpoint(ens, path, extra={"movie_frames_run": True, "names": names}, arrays=arrays)


def _resume(path, device, names, params):
    """(ens, frame_t, pos, vel, series) from a checkpoint of ``_checkpoint``; refuses another run's."""
    from warplane.io.checkpoint import read_checkpoint

    state, extra = read_checkpoint(path)
    ens = wl.Ensemble.from_state_dict(state, device=device)
    if extra.get("names") != names or list(ens.params) != params:
        raise SystemExit(f"{path} holds another run ({extra.get('names')}, {list(ens.params)}); "
                         "remove it or use another --out")
    arr = extra["arrays"]
    pos = {n: list(arr[f"{n}_pos"]) for n in names}
    vel = {n: list(arr[f"{n}_vel"]) for n in names}
    return ens, list(arr["frame_time"]), pos, vel, [list(r) for r in arr["series"]]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--t-end", type=float, default=10000.0)
    ap.add_argument("--frame-every", type=float, default=25.0)
    ap.add_argument("--phi-every", type=float, default=1.0)
    ap.add_argument("--points", nargs="+", default=list(POINTS), choices=list(POINTS))
    ap.add_argument("--precision", default=None, choices=["float32", "float64"],
                    help="default: the device's (float32 on CUDA, float64 on the CPU)")
    ap.add_argument("--checkpoint-every", type=float, default=0.0,
                    help="time units between checkpoints (DIR/movie.ckpt.npz; a rerun continues from it); 0: none")
    a = ap.parse_args(argv)
    if a.checkpoint_every < 0:
        raise SystemExit(f"--checkpoint-every must be >= 0 time units, got {a.checkpoint_every}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    base = wl.Params(L=80.0)
    names = list(dict.fromkeys(a.points))
    params = [base.replace(V0=POINTS[n][0], friction_ratio=POINTS[n][1]) for n in names]
    dt = base.dt
    frame_steps = int(round(a.frame_every / dt))
    phi_steps = int(round(a.phi_every / dt))
    ckpt_steps = int(round(a.checkpoint_every / dt))
    if ckpt_steps and ckpt_steps % frame_steps:
        raise SystemExit(f"--checkpoint-every ({a.checkpoint_every}) must be a multiple of --frame-every "
                         f"({a.frame_every})")
    end = int(round(a.t_end / dt))
    L = base.L
    ckpt = out / "movie.ckpt.npz"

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
    if ckpt_steps and ckpt.exists():
        ens, frame_t, pos, vel, series = _resume(ckpt, a.device, names, params)
        resumed_at = ens.time
        print(f"resumed from {ckpt} at t = {ens.time:g} ({len(frame_t)} frames)", flush=True)
    else:
        resumed_at = None
        ens = wl.Ensemble(params, seeds=[SEED] * len(params), device=a.device, precision=a.precision)
        pos, vel, frame_t, series = {n: [] for n in names}, {n: [] for n in names}, [], []
        frame(ens)
        phi(ens)
    ens.attach(frame, every=frame_steps)
    ens.attach(phi, every=phi_steps)
    if ckpt_steps:
        ens.attach(lambda e: _checkpoint(e, ckpt, frame_t, pos, vel, series, names), every=ckpt_steps)
    ens.run(max(end - ens.step, 0))
    wall = time.perf_counter() - t0
    ser = np.array(series)
    for r, n in enumerate(names):
        with atomic_write(out / f"{n}_pos.npz") as fh:
            np.savez_compressed(fh, positions=np.stack(pos[n]), species=ens.snapshot(r).species,
                                time=np.array(frame_t), L=L)
        with atomic_write(out / f"{n}_vel.npz") as fh:
            np.savez_compressed(fh, velocities=np.stack(vel[n]), time=np.array(frame_t),
                                series_time=ser[:, 0], phi=ser[:, 1 + 3 * r], phi_y=ser[:, 2 + 3 * r],
                                drift_velocity=ser[:, 3 + 3 * r])
    meta = dict(points={n: dict(V0=p.V0, friction_ratio=p.friction_ratio, ax=p.ax, L=p.L, seed=SEED)
                        for n, p in zip(names, params)},
                device=a.device, card=device_name(ens.device),
                precision=ens.precision, t_end=a.t_end, frame_every=a.frame_every, phi_every=a.phi_every,
                frames=len(frame_t), wall_seconds=wall, resumed_at=resumed_at, step_path=ens.engine.plan.path)
    with atomic_write(out / "movie_frames.json", "w") as fh:
        fh.write(json.dumps(meta, indent=1))
    print(json.dumps(meta))


if __name__ == "__main__":
    main()
