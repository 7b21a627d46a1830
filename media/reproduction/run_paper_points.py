"""The paper's state points at L = 80 (N = 6400) as GPU replica ensembles; results into --out.

Stage A  the unstated a_x: friction_ratio = 1, a grid of a_x x V0; flow onset per a_x.
Stage B  the phase diagram (Fig. 4): V0 x friction_ratio at a_x = 1 (default) and at the a_x of
         stage A whose onset is closest to the paper's V0 ~ 2; Phi, Phi_y, u_d time series, phases;
         Fig. 3 profiles (V0 = 4, ratio 1), Fig. 6 C_yy (V0 = 4, ratio 0), Fig. 2 snapshots
         (V0 = 5, ratio 0.2), Fig. 5 Phi(t) (V0 = 5, ratio 0.5) from the same replicas.
Stage C  system size: L = 40 and 120 at (V0 = 4, ratio 1) and (V0 = 5, ratio 0.2).

    python media/reproduction/run_paper_points.py --device cuda:0 --t-end 1000 --out DIR

Writes DIR/stage_a.npz, DIR/stage_b_ax<ax>.npz (+ profiles, correlation, snapshots), DIR/stage_c.npz,
DIR/summary.json, and prints a summary table last.
"""

import argparse
import json
import os
import sys
import time

import numpy as np
from matplotlib.figure import Figure

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane import analysis, render  # noqa: E402
from warplane.triggers import Periodic  # noqa: E402

V0_ONSET = [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0]
AX_LIST = [0.5, 1.0, 2.0, 4.0, 8.0]
V0_ONSET_FINE = [1.5, 1.75, 2.0, 2.25, 2.5, 3.0]
AX_LIST_FINE = [1.0, 1.25, 1.5, 1.75, 2.0]
V0_GRID = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
FR_GRID = [0.0, 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 1.0]


def run_recorded(ens, steps, every, hooks=()):
    """Run a fresh ensemble ``steps`` steps, recording thermo() every ``every`` steps (and at the
    end); hooks(ens) at each record.  The record is attached to the ensemble's run loop."""
    rows = []

    def record(e):
        rows.append(e.thermo())
        for h in hooks:
            h(e)

    t0 = time.perf_counter()
    ens.attach(record, Periodic(every))
    try:
        ens.run(steps)
    finally:
        ens.detach(record)
    if steps and ens.step % every:      # the last, shorter interval
        record(ens)
    wall = time.perf_counter() - t0
    keys = rows[0].keys()
    return {k: np.array([r[k] for r in rows]) for k in keys}, wall


#: Onset criterion of the t = 500 scans: mean drift >= 0.1 V0 (see flow_onset).
FLOW_ONSET = 0.1


def flow_onset(V0s, ud_mean):
    """Smallest V0 whose mean drift reaches FLOW_ONSET = 0.1 V0, NaN if none.

    This is the onset criterion of the stored t = 500 scans (docs/reproduction.md), kept so that a
    rerun reproduces them; it is ten times analysis.phases.FLOW_MIN (0.01), the flow/no-flow threshold
    of the phase labels, which a run just above the threshold passes long before its drift reaches 0.1 V0."""
    for v, u in zip(V0s, ud_mean):
        if u / v >= FLOW_ONSET:
            return v
    return float("nan")


def second_half_mean(series, key):
    t = series["time"][:, 0] if series["time"].ndim > 1 else series["time"]
    w = t >= 0.5 * (t[0] + t[-1])
    return series[key][w].mean(axis=0)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--t-end", type=float, default=1000.0)
    ap.add_argument("--t-onset", type=float, default=500.0)
    ap.add_argument("--thermo-every", type=int, default=1000)
    ap.add_argument("--out", required=True)
    ap.add_argument("--stages", default="abc")
    ap.add_argument("--ax", type=float, default=None, help="a_x of stages B/C besides 1 (default: stage A's best)")
    ap.add_argument("--fine-onset", action="store_true", help="stage A on a finer a_x x V0 grid, 2 seeds per point")
    ap.add_argument("--only-best", action="store_true", help="stage B at the best a_x only (not also at a_x = 1)")
    ap.add_argument("--L", type=float, default=80.0, help="box side of stages A and B (smoke tests: 12)")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    base = wl.Params(L=args.L)
    dt = base.dt
    summary = {"t_end": args.t_end, "t_onset": args.t_onset, "device": args.device, "L": args.L}
    lines = []

    best_ax = 1.0 if args.ax is None else args.ax
    if "a" in args.stages:
        global AX_LIST, V0_ONSET
        n_seeds = 1
        if args.fine_onset:
            AX_LIST, V0_ONSET, n_seeds = AX_LIST_FINE, V0_ONSET_FINE, 2
        params = [base.replace(ax=a, V0=v, friction_ratio=1.0) for a in AX_LIST for v in V0_ONSET for _ in range(n_seeds)]
        ens = wl.Ensemble(params, seeds=list(range(len(params))), device=args.device)
        ser, wall = run_recorded(ens, int(round(args.t_onset / dt)), args.thermo_every)
        # mean over the seeds of each (a_x, V0)
        ud = second_half_mean(ser, "drift_velocity").reshape(len(AX_LIST), len(V0_ONSET), n_seeds).mean(axis=2)
        phi = second_half_mean(ser, "order_parameter").reshape(len(AX_LIST), len(V0_ONSET), n_seeds).mean(axis=2)
        onset = [flow_onset(V0_ONSET, ud[i]) for i in range(len(AX_LIST))]
        np.savez_compressed(os.path.join(args.out, "stage_a_fine.npz" if args.fine_onset else "stage_a.npz"), ax=AX_LIST, V0=V0_ONSET, ud=ud, phi=phi,
                            onset=onset, time=ser["time"], ud_t=ser["drift_velocity"], phi_t=ser["order_parameter"])
        finite = [(abs(o - 2.0), a) for o, a in zip(onset, AX_LIST) if np.isfinite(o)]
        best_ax = (min(finite)[1] if finite else 1.0) if args.ax is None else args.ax
        summary["stage_a"] = {"ax": AX_LIST, "V0": V0_ONSET, "onset": onset, "best_ax": best_ax,
                              "ud_over_V0": (ud / np.array(V0_ONSET)).round(3).tolist(), "phi": phi.round(3).tolist(),
                              "wall_s": wall, "replicas": len(params)}
        lines.append(f"stage A: {len(params)} replicas, t = {args.t_onset}, wall {wall:.0f} s")
        for a, o, row in zip(AX_LIST, onset, ud / np.array(V0_ONSET)):
            lines.append(f"  ax = {a:4}: onset V0 = {o}, u_d/V0 = {np.round(row, 2).tolist()}")
        lines.append(f"  best ax (onset closest to 2): {best_ax}")
        fig = Figure(figsize=(5, 3.4), layout="constrained")
        axp = fig.add_subplot()
        for a, row in zip(AX_LIST, ud / np.array(V0_ONSET)):
            axp.plot(V0_ONSET, row, "o-", label=f"$a_x = {a:g}$")
        axp.axhline(0.1, color="0.6", lw=0.6, ls=":")
        axp.axvline(2.0, color="0.6", lw=0.6, ls="--")
        axp.set_xlabel(r"$V_0$")
        axp.set_ylabel(r"$\langle u_d \rangle / V_0$")
        axp.set_title(f"flow onset at $a_y/a_x = 1$, L = {args.L:g}, t = {args.t_onset:g}", fontsize="medium")
        axp.legend(fontsize="small", frameon=False)
        render.save_figure(fig, os.path.join(args.out, "onset_ax_fine.png" if args.fine_onset else "onset_ax.png"))

    if "b" in args.stages:
        summary["stage_b"] = {}
        for ax in ([best_ax] if args.only_best else sorted({1.0, best_ax})):
            pts = [(v, fr) for v in V0_GRID for fr in FR_GRID]
            params = [base.replace(ax=ax, V0=v, friction_ratio=fr) for v, fr in pts]
            ens = wl.Ensemble(params, seeds=list(range(len(params))), device=args.device)
            i_prof = pts.index((4.0, 1.0))
            i_corr = pts.index((4.0, 0.0))
            i_fig2 = pts.index((5.0, 0.2))
            prof = analysis.Profiles(args.L, t_min=0.5 * args.t_end)
            corr = analysis.VelocityCorrelation(cell_size=2.0)
            fig2 = []
            steps = int(round(args.t_end / dt))
            marks = {int(steps * f) // args.thermo_every * args.thermo_every for f in (0.05, 0.25, 1.0)}

            def hook(e):
                if e.time >= 0.5 * args.t_end and e.step % (5 * args.thermo_every) == 0:
                    prof.accumulate(e.snapshot(i_prof))
                    corr.accumulate(e.snapshot(i_corr))
                if e.step in marks:
                    s = e.snapshot(i_fig2)
                    fig2.append((s.time, s.positions.astype(np.float32), s.velocities.astype(np.float32)))

            ser, wall = run_recorded(ens, steps, args.thermo_every, hooks=[hook])
            labels, feats = [], []
            for r, p in enumerate(params):
                d = {k: ser[k][:, r] for k in ("drift_velocity", "order_parameter", "order_parameter_y",
                                               "kinetic_energy_x", "kinetic_energy_y")}
                d["time"] = ser["time"]
                f = analysis.phase_features(d, params=p)
                feats.append(f.as_dict())
                labels.append(analysis.classify_features(f))
            tag = f"ax{ax:g}"
            np.savez_compressed(os.path.join(args.out, f"stage_b_{tag}.npz"), V0=[v for v, _ in pts],
                                friction_ratio=[fr for _, fr in pts], time=ser["time"],
                                phi_t=ser["order_parameter"], phi_y_t=ser["order_parameter_y"],
                                ud_t=ser["drift_velocity"], kx_t=ser["kinetic_energy_x"], ky_t=ser["kinetic_energy_y"],
                                phase=np.array(labels))
            last = ens.snapshot(i_prof)
            np.savez_compressed(os.path.join(args.out, f"profiles_{tag}.npz"), y=prof.y, density=prof.density,
                                temperature=prof.temperature, mean_u=prof.mean_u,
                                positions=last.positions.astype(np.float32), velocities=last.velocities.astype(np.float32),
                                species=last.species, time=last.time)
            np.savez_compressed(os.path.join(args.out, f"correlation_{tag}.npz"), map=corr.map, along_x=corr.along_x,
                                along_y=corr.along_y, lags=corr.lags, first_zero_x=corr.first_zero_x,
                                first_zero_y=corr.first_zero_y, dx=corr.dx)
            np.savez_compressed(os.path.join(args.out, f"fig2_snapshots_{tag}.npz"),
                                time=[f[0] for f in fig2], positions=np.array([f[1] for f in fig2]),
                                velocities=np.array([f[2] for f in fig2]),
                                species=ens.snapshot(i_fig2).species)
            # figures: Fig. 2 (three times), Fig. 3, Fig. 4, Fig. 5, Fig. 6
            p2 = params[i_fig2]
            sp = ens.snapshot(i_fig2).species
            frames = [render.render_frame(wl.Snapshot(f[1], f[2], sp, args.L, f[0], int(round(f[0] / dt))), params=p2,
                                          width_px=768) for f in fig2]
            import imageio.v2 as imageio
            imageio.imwrite(os.path.join(args.out, f"fig2_{tag}.png"), np.concatenate(frames, axis=0))
            render.save_figure(render.figure_lanes(ens.snapshot(i_prof), prof, params=params[i_prof]),
                               os.path.join(args.out, f"fig3_{tag}.png"))
            phi_mean = np.array([f["phi"] for f in feats])
            flow_labels = [lab if lab in ("no-flow", "jammed") else "flow" for lab in labels]
            render.save_figure(render.figure_phase_diagram([v for v, _ in pts], [fr for _, fr in pts], phi_mean,
                                                           flow_labels, title=f"$a_x = {ax:g}$, L = {args.L:g}, t = {args.t_end:g}"),
                               os.path.join(args.out, f"fig4_{tag}.png"))
            i5 = pts.index((5.0, 0.5))
            i5b = pts.index((5.0, 1.0))
            render.save_figure(render.figure_order_parameter(ser["time"], np.stack([ser["order_parameter"][:, i5],
                                                                                         ser["order_parameter"][:, i5b]]),
                                                             labels=[r"$a_y/a_x = 0.5$", r"$a_y/a_x = 1$"]),
                               os.path.join(args.out, f"fig5_{tag}.png"))
            render.save_figure(render.figure_correlation(corr, title=f"$a_y/a_x = 0$, $V_0 = 4$, $a_x = {ax:g}$"),
                               os.path.join(args.out, f"fig6_{tag}.png"))
            summary["stage_b"][tag] = {
                "points": [{"V0": v, "friction_ratio": fr, "phase": lab, **{k: round(float(x), 4) for k, x in f.items()}}
                           for (v, fr), lab, f in zip(pts, labels, feats)],
                "first_zero_x": float(corr.first_zero_x), "first_zero_y": float(corr.first_zero_y),
                "wall_s": wall, "replicas": len(params)}
            lines.append(f"stage B {tag}: {len(params)} replicas, t = {args.t_end}, wall {wall:.0f} s; "
                         f"C_yy zeros x_c = {corr.first_zero_x:.1f}, y_c = {corr.first_zero_y:.1f}")
            grid = np.array(labels).reshape(len(V0_GRID), len(FR_GRID))
            lines.append("  V0 \\ a_y/a_x " + " ".join(f"{fr:>10}" for fr in FR_GRID))
            for v, row, fr_phi in zip(V0_GRID, grid, np.array([f["phi"] for f in feats]).reshape(grid.shape)):
                lines.append(f"  {v:>12} " + " ".join(f"{lab[:5]:>5}:{ph:.2f}" for lab, ph in zip(row, fr_phi)))

    if "c" in args.stages:
        out = {}
        for L in (40.0, 120.0):
            ps = [wl.Params(L=L, ax=best_ax, V0=4.0, friction_ratio=1.0), wl.Params(L=L, ax=best_ax, V0=5.0, friction_ratio=0.2)]
            ens = wl.Ensemble(ps, seeds=[0, 1], device=args.device)
            ser, wall = run_recorded(ens, int(round(args.t_end / dt)), args.thermo_every)
            out[f"L{L:g}"] = {"phi": second_half_mean(ser, "order_parameter").round(3).tolist(),
                              "ud": second_half_mean(ser, "drift_velocity").round(3).tolist(), "wall_s": wall}
            np.savez_compressed(os.path.join(args.out, f"stage_c_L{L:g}.npz"), time=ser["time"],
                                phi_t=ser["order_parameter"], ud_t=ser["drift_velocity"])
            lines.append(f"stage C L = {L:g}: (V0=4, ratio 1) and (V0=5, ratio 0.2) at ax = {best_ax}: "
                         f"Phi = {out[f'L{L:g}']['phi']}, u_d = {out[f'L{L:g}']['ud']}, wall {wall:.0f} s")
        summary["stage_c"] = out

    with open(os.path.join(args.out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=1, default=float)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
