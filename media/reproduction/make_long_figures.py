"""Figures 2, 3, 5 and 6 of the reproduction from the output of run_long_points.py (no GPU needed).

    python media/reproduction/make_long_figures.py RESULTS_DIR [--tag t10000] [--out media/reproduction]

fig2_<tag>.png  snapshots + velocity field of (V0 = 5, a_y/a_x = 0.2), seed --seed, at --fig2-times
fig3_<tag>.png  (V0 = 4, a_y/a_x = 1): last snapshot and the T_A, rho_A, <u> profiles (t >= average_from)
fig5_<tag>.png  Phi(t) of (V0 = 5, a_y/a_x = 0.5), every seed, with (V0 = 4, a_y/a_x = 1) for comparison
fig6_<tag>.png  C_yy of (V0 = 4, a_y/a_x = 0), the mean of the seeds' maps (t >= average_from)
Prints the numbers quoted in docs/reproduction.md.
"""

import argparse
import os
import sys

import imageio.v3 as iio
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane import analysis, render  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    ap.add_argument("--tag", default="t10000")
    ap.add_argument("--seed", type=int, default=0, help="seed shown in Figs. 2 and 3")
    ap.add_argument("--fig2-times", default="100,500,10000")
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    a = ap.parse_args(argv)
    d = np.load(os.path.join(a.results, "long_points.npz"))
    an = np.load(os.path.join(a.results, "long_analysis.npz"))
    reps = list(zip(d["V0"].tolist(), d["friction_ratio"].tolist(), d["seed"].tolist()))
    L, ax = float(d["L"]), float(d["ax"])

    def rep(v, fr, s):
        return reps.index((v, fr, s))

    def params(i):
        return wl.Params(L=L, ax=ax, V0=reps[i][0], friction_ratio=reps[i][1])

    def snapshot(i, k):
        t = float(d["snapshot_time"][k])
        return wl.Snapshot(d["positions"][k, i], d["velocities"][k, i], d["species"][i], L, t,
                           int(round(t / params(i).dt)))

    times = list(d["snapshot_time"])
    # Fig. 2
    i2 = rep(5.0, 0.2, a.seed)
    want = [float(t) for t in a.fig2_times.split(",")]
    ks = [int(np.argmin(np.abs(np.array(times) - t))) for t in want]
    frames = [render.render_frame(snapshot(i2, k), params=params(i2), width_px=768) for k in ks]
    iio.imwrite(os.path.join(a.out, f"fig2_{a.tag}.png"), np.concatenate(frames, axis=0))
    # Fig. 3
    i3 = rep(4.0, 1.0, a.seed)
    prof = analysis.Profiles.from_arrays(L=L, y=an["y"], density=an["density"][i3],
                                         temperature=an["temperature"][i3], mean_u=an["mean_u"][i3],
                                         n_frames=int(an["frames"]))
    render.save_figure(render.figure_lanes(snapshot(i3, len(times) - 1), prof, params=params(i3)),
                       os.path.join(a.out, f"fig3_{a.tag}.png"))
    # Fig. 5
    seeds5 = [s for v, fr, s in reps if (v, fr) == (5.0, 0.5)]
    curves = [d["order_parameter"][:, rep(5.0, 0.5, s)] for s in seeds5] + [d["order_parameter"][:, i3]]
    labels = [rf"$V_0 = 5$, $a_y/a_x = 0.5$, seed {s}" for s in seeds5] + [rf"$V_0 = 4$, $a_y/a_x = 1$, seed {a.seed}"]
    render.save_figure(render.figure_order_parameter(d["time"], np.stack(curves), labels=labels),
                       os.path.join(a.out, f"fig5_{a.tag}.png"))
    # Fig. 6
    i6 = [rep(4.0, 0.0, s) for v, fr, s in reps if (v, fr) == (4.0, 0.0)]
    lags = an["cyy_lags"]
    corr = analysis.VelocityCorrelation.from_map(an["cyy_map"][i6].mean(axis=0), float(lags[1] - lags[0]))
    render.save_figure(render.figure_correlation(corr, title=rf"$a_y/a_x = 0$, $V_0 = 4$, L = {L:g}, "
                                                             rf"mean of {len(i6)} seeds"),
                       os.path.join(a.out, f"fig6_{a.tag}.png"))

    print(f"averages over t >= {float(an['average_from']):g} ({int(an['frames'])} frames per replica)")
    print(f"Fig. 6: mean map x_c = {corr.first_zero_x:.1f}, y_c = {corr.first_zero_y:.1f}; per seed x_c = "
          f"{np.round(an['cyy_first_zero_x'][i6], 1).tolist()}, y_c = {np.round(an['cyy_first_zero_y'][i6], 1).tolist()}")
    for i in [rep(4.0, 1.0, s) for v, fr, s in reps if (v, fr) == (4.0, 1.0)]:
        T, rho, u = an["temperature"][i], an["density"][i], an["mean_u"][i]
        inside = np.abs(u) >= 0.98 * np.abs(u).max()         # the lanes' plateaus
        peaks = T >= 0.5 * T.max()                            # the interfaces
        print(f"Fig. 3 seed {reps[i][2]}: T_A lowest {T.min():.3f}, median {np.median(T):.3f}, at interfaces max {T.max():.2f}; "
              f"rho_A inside {rho[inside].mean():.3f}, at interfaces {rho[peaks].mean():.3f}; "
              f"<u> plateaus {_mean(u[inside & (u > 0)])} / {_mean(u[inside & (u < 0)])}")


def _mean(a):
    """The mean with a sign, or "none" for an empty selection (a tiny test run may have one plateau only)."""
    return f"{a.mean():+.2f}" if a.size else "none"


if __name__ == "__main__":
    main()
