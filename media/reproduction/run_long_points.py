"""A few of the paper's state points at L = 80 run to the paper's length (t = 10^4), as one ensemble.

    python media/reproduction/run_long_points.py --device cuda:0 --t-end 10000 --out DIR

Points (a_x = 1): (V0, a_y/a_x) = (5, 0.5) Fig. 5, (5, 0.2) Fig. 2, (4, 0) Fig. 6, (4, 1) Fig. 3.
Writes DIR/long_points.npz (time, Phi(t), Phi_y(t), u_d(t) per point, final snapshots) every
--save-every time units, so an interrupted run still leaves its results; prints a summary last.
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402

POINTS = [(5.0, 0.5), (5.0, 0.2), (4.0, 0.0), (4.0, 1.0)]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--t-end", type=float, default=10000.0)
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--ax", type=float, default=1.0)
    ap.add_argument("--thermo-every", type=int, default=1000)
    ap.add_argument("--save-every", type=float, default=1000.0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    params = [wl.Params(L=a.L, ax=a.ax, V0=v, friction_ratio=fr) for v, fr in POINTS]
    ens = wl.Ensemble(params, seeds=list(range(len(params))), device=a.device)
    dt = params[0].dt
    steps = int(round(a.t_end / dt))
    save_steps = int(round(a.save_every / dt))
    rows = []
    t0 = time.perf_counter()

    def save():
        keys = ("time", "order_parameter", "order_parameter_y", "drift_velocity")
        data = {k: np.array([r[k] for r in rows]) for k in keys}
        snaps = ens.snapshots()
        tmp = os.path.join(a.out, "long_points.tmp.npz")
        np.savez_compressed(tmp, V0=[v for v, _ in POINTS], friction_ratio=[fr for _, fr in POINTS], ax=a.ax,
                            L=a.L, wall_s=time.perf_counter() - t0,
                            positions=np.array([s.positions for s in snaps], dtype=np.float32),
                            velocities=np.array([s.velocities for s in snaps], dtype=np.float32),
                            species=np.array([s.species for s in snaps]), **data)
        os.replace(tmp, os.path.join(a.out, "long_points.npz"))

    while ens.step < steps:
        ens.run(min(a.thermo_every, steps - ens.step))
        th = ens.thermo()
        rows.append({k: th[k] for k in ("order_parameter", "order_parameter_y", "drift_velocity")} | {"time": ens.time})
        if ens.step % save_steps == 0 or ens.step == steps:
            save()
    t = np.array([r["time"] for r in rows])
    phi = np.array([r["order_parameter"] for r in rows])
    ud = np.array([r["drift_velocity"] for r in rows])
    w = t >= 0.5 * t[-1]
    print(f"L = {a.L:g}, a_x = {a.ax:g}, t = {t[-1]:g}, wall {time.perf_counter() - t0:.0f} s")
    for k, (v, fr) in enumerate(POINTS):
        print(f"  V0 = {v:g}, a_y/a_x = {fr:g}: Phi = {phi[w, k].mean():.3f} +- {phi[w, k].std():.3f} "
              f"(min {phi[w, k].min():.2f}, max {phi[w, k].max():.2f}), u_d/V0 = {ud[w, k].mean() / v:.3f}")


if __name__ == "__main__":
    main()
