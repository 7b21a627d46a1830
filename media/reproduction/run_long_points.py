"""The paper's figure points at L = 80 run to the paper's length (t = 10^4), several seeds, one ensemble.

    python media/reproduction/run_long_points.py --device cuda:0 --t-end 10000 --seeds 3 --out DIR

Points (a_x = 1 unless --ax): (V0, a_y/a_x) = (5, 0.5) Fig. 5, (5, 0.2) Fig. 2, (4, 0) Fig. 6,
(4, 1) Fig. 3; seeds 0 .. --seeds-1 of the initial protocol at each.  Writes into DIR, atomically,
every --save-every time units (an interrupted run still leaves its results):

* ``long_points.npz``: Phi(t), Phi_y(t), u_d(t), K_x(t), K_y(t) every --thermo-every steps for every
  replica; snapshots (float32) of every replica at the times of ``--snapshot-times`` and at the end.
* ``long_analysis.npz``: for every replica, C_yy (eq. correlation, 2 sigma cells) and the T_A, rho_A,
  <u> profiles (eqs. T-def, rho-def; 1 sigma strips), both averaged over t >= --average-from (default
  t_end / 2, the paper's 5000 <= t <= 10^4) from a frame every --frame-every time units.
* with --movies: ``movie_V0-<V0>_ratio-<ratio>.mp4`` of seed 0 of each point, --movie-frames frames over
  the part of the run given by MOVIE_SPAN, rendered after the run in worker processes.

Prints a summary table last.
"""

import argparse
import importlib.util
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane import analysis  # noqa: E402
from warplane.sweep import StatePoint, point_result  # noqa: E402
from warplane.triggers import Periodic  # noqa: E402

POINTS = [(5.0, 0.5), (5.0, 0.2), (4.0, 0.0), (4.0, 1.0)]
#: per point: the part of the run its movie spans (Fig. 5's point the whole run, the others the first quarter)
MOVIE_SPAN = {(5.0, 0.5): 1.0, (5.0, 0.2): 0.25, (4.0, 0.0): 0.25, (4.0, 1.0): 0.25}
SERIES = ("order_parameter", "order_parameter_y", "drift_velocity", "kinetic_energy_x", "kinetic_energy_y")


def _render_movie(job):
    """Worker: one MP4 from saved frames (positions, velocities float32) of one replica."""
    path, params_dict, species, frames = job
    from warplane.render import FrameRenderer, MovieWriter

    params = wl.Params.from_dict(params_dict)
    renderer = FrameRenderer(params, width_px=768, speed_max=params.V0)
    with MovieWriter(path, fps=25, renderer=renderer, crf=30, preset="medium") as movie:
        for t, x, v in frames:
            movie.write(wl.Snapshot(x, v, species, params.L, t, int(round(t / params.dt))))
    return path, os.path.getsize(path)


def _zero(corr, axis):
    """First zero of C_yy along x or y; NaN where the transverse velocity vanishes (no correlation)."""
    return corr.zero_crossings(still=float("nan"))[0 if axis == "x" else 1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--t-end", type=float, default=10000.0)
    ap.add_argument("--average-from", type=float, default=None)
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--ax", type=float, default=1.0)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--thermo-every", type=int, default=1000)
    ap.add_argument("--frame-every", type=float, default=20.0, help="time between C_yy / profile frames")
    ap.add_argument("--save-every", type=float, default=1000.0)
    ap.add_argument("--snapshot-times", default="100,500,1000,2000,5000")
    ap.add_argument("--movies", action="store_true")
    ap.add_argument("--movie-frames", type=int, default=250, help="frames per movie (+ the one at t = 0)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    if a.movies:
        if importlib.util.find_spec("imageio_ffmpeg") is None:   # MovieWriter's encoder: fail now, not after the run
            ap.error("--movies needs the imageio-ffmpeg package (pip install imageio-ffmpeg)")
    os.makedirs(a.out, exist_ok=True)
    t_avg = 0.5 * a.t_end if a.average_from is None else a.average_from
    reps = [(v, fr, s) for v, fr in POINTS for s in range(a.seeds)]
    params = [wl.Params(L=a.L, ax=a.ax, V0=v, friction_ratio=fr) for v, fr, _ in reps]
    ens = wl.Ensemble(params, seeds=[s for _, _, s in reps], device=a.device)
    dt = params[0].dt
    steps = int(round(a.t_end / dt))
    save_steps = int(round(a.save_every / dt))
    frame_steps = int(round(a.frame_every / dt))
    snap_steps = sorted({int(round(float(t) / dt)) for t in a.snapshot_times.split(",") if t} | {steps})
    corrs = [analysis.VelocityCorrelation(cell_size=2.0) for _ in reps]
    profs = [analysis.Profiles(a.L, t_min=t_avg) for _ in reps]
    movie_rep = {(v, fr): reps.index((v, fr, 0)) for v, fr in POINTS} if a.movies else {}
    te = a.thermo_every
    movie_steps = {pt: max(te, int(round(f * steps / a.movie_frames / te)) * te) for pt, f in MOVIE_SPAN.items()}
    movie_frames = {pt: [] for pt in movie_rep}
    species = np.array([s.species for s in ens.snapshots()])   # fixed for the whole run
    snaps = {}
    rows = []
    t0 = time.perf_counter()

    def save():
        data = {k: np.array([r[k] for r in rows], dtype=np.float32 if k in SERIES else None) for k in rows[0]}
        keys = sorted(snaps)
        tmp = os.path.join(a.out, "long_points.tmp.npz")
        np.savez_compressed(tmp, V0=[v for v, _, _ in reps], friction_ratio=[fr for _, fr, _ in reps],
                            seed=[s for _, _, s in reps], ax=a.ax, L=a.L, t_end=a.t_end, wall_s=time.perf_counter() - t0,
                            snapshot_time=np.array([k * dt for k in keys]),
                            positions=np.array([snaps[k][0] for k in keys]), velocities=np.array([snaps[k][1] for k in keys]),
                            species=species, **data)
        os.replace(tmp, os.path.join(a.out, "long_points.npz"))
        if corrs[0].n_frames:
            tmp = os.path.join(a.out, "long_analysis.tmp.npz")
            np.savez_compressed(tmp, average_from=t_avg, frames=corrs[0].n_frames,
                                cyy_map=np.array([c.map for c in corrs]), cyy_along_x=np.array([c.along_x for c in corrs]),
                                cyy_along_y=np.array([c.along_y for c in corrs]), cyy_lags=corrs[0].lags,
                                cyy_first_zero_x=np.array([_zero(c, "x") for c in corrs]),
                                cyy_first_zero_y=np.array([_zero(c, "y") for c in corrs]),
                                y=profs[0].y, density=np.array([p.density for p in profs]),
                                temperature=np.array([p.temperature for p in profs]),
                                mean_u=np.array([p.mean_u for p in profs]))
            os.replace(tmp, os.path.join(a.out, "long_analysis.npz"))

    def record():
        th = ens.thermo()
        rows.append({"time": ens.time, "step": ens.step, **{k: np.asarray(th[k], dtype=np.float64) for k in SERIES}})

    def take_frames():
        """Snapshots, C_yy/profile frames and movie frames due at this step, from one host copy."""
        k = ens.step
        in_window = k > 0 and k % frame_steps == 0 and ens.time >= t_avg - 1e-9
        snap_due = k > 0 and k in snap_steps
        movie_due = [(pt, r) for pt, r in movie_rep.items() if k % movie_steps[pt] == 0 and k <= MOVIE_SPAN[pt] * steps]
        if not (in_window or snap_due or movie_due):
            return
        ss = ens.snapshots()
        if snap_due:
            snaps[k] = (np.array([s.positions for s in ss], dtype=np.float32),
                        np.array([s.velocities for s in ss], dtype=np.float32))
        if in_window:
            for c, p, s in zip(corrs, profs, ss):
                c.accumulate(s)
                p.accumulate(s)
        for pt, r in movie_due:
            movie_frames[pt].append((ss[r].time, ss[r].positions.astype(np.float32), ss[r].velocities.astype(np.float32)))

    record()
    take_frames()
    # the periodic work on the ensemble's run loop: rows and frames every thermo_every steps, the
    # results file at the thermo steps that are multiples of save_every (and at the end)
    save_every = math.lcm(te, save_steps)
    ops = [(lambda e: record(), te), (lambda e: take_frames(), te), (lambda e: save(), save_every)]
    for op, k in ops:
        ens.attach(op, Periodic(k))
    try:
        ens.run(steps - ens.step)
    finally:
        for op, _ in ops:
            ens.detach(op)
    if ens.step % te:               # the last, shorter interval
        record()
        take_frames()
    if ens.step % save_every:
        save()
    wall = time.perf_counter() - t0

    movies = []
    if movie_rep:
        jobs = [(os.path.join(a.out, f"movie_V0-{v:g}_ratio-{fr:g}.mp4"), params[r].to_dict(),
                 species[r], movie_frames[(v, fr)]) for (v, fr), r in movie_rep.items()]
        try:
            with ProcessPoolExecutor(max_workers=len(jobs), mp_context=get_context("spawn")) as pool:
                movies = list(pool.map(_render_movie, jobs))
        except Exception as err:   # the run's data is saved already; say why the movies are missing
            print(f"movies not rendered: {type(err).__name__}: {err}")

    data = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    results = []
    for i, (p, (v, fr, s)) in enumerate(zip(params, reps)):
        series = {k: (data[k][:, i] if data[k].ndim > 1 else data[k]) for k in data}
        results.append(point_result(StatePoint(p, s), series, t_avg, corrs[i] if corrs[i].n_frames else None))
    with open(os.path.join(a.out, "long_points.json"), "w") as fh:
        json.dump(results, fh, indent=1)
    print(f"L = {a.L:g}, a_x = {a.ax:g}, t = {data['time'][-1]:g}, {len(reps)} replicas, wall {wall:.0f} s; "
          f"averages over t >= {t_avg:g}")
    print(f"{'V0':>4} {'ratio':>5} {'seed':>4} {'Phi':>6} {'std':>5} {'Phi_y':>6} {'u_d/V0':>7} {'T_x':>6} {'T_y':>6} "
          f"{'x_c':>5} {'y_c':>5}  phase")
    for r in results:
        print(f"{r['V0']:4g} {r['friction_ratio']:5g} {r['seed']:4d} {r['order_parameter']:6.3f} "
              f"{r['order_parameter_std']:5.3f} {r['order_parameter_y']:6.3f} {r['flow']:7.3f} {r['temperature_x']:6.3f} "
              f"{r['temperature_y']:6.3f} {r.get('cyy_first_zero_x') or float('nan'):5.1f} "
              f"{r.get('cyy_first_zero_y') or float('nan'):5.1f}  {r['phase']}")
    for path, size in movies:
        print(f"movie {os.path.basename(path)}: {size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
