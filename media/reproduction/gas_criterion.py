"""The transverse coherence kappa per state point, from the runs of run_gas_criterion.py.

    python media/reproduction/run_gas_criterion.py --out SCRATCH          # L = 40, float64, CPU (~4 min a point)
    python media/reproduction/gas_criterion.py SCRATCH [SCRATCH ...] [--long media/reproduction/results/long_points_t10000.npz]
        [--out media/reproduction/results/gas_criterion]

For each run in SCRATCH: the sweep's point scalars (``warplane.sweep.point_result`` on the series, with
C_yy from the frames: Phi, u_d/V0, T_x, T_y, x_c, y_c, phase), the window energy balance
(``analysis.point_energy_balance``: Q'_ex,y / Q'_ex), and ``analysis.TransverseCoherence`` of the frames
at 1, 2 and 4 sigma cells: kappa, its null standard error (independent velocities) and a block
error (standard deviation of the means of blocks of 10 frames / sqrt(blocks), which also counts the
frames' correlation in time); and the local demixing psi of the species (``analysis.SpeciesDemixing``,
first-shell pairs r < 1.5 sigma, 0 for a random mixture) with its block error.  With --long, the same
kappa and psi at L = 80 from the snapshots stored in ``long_points_t10000.npz`` (t = 2000 and 10^4,
float32 GPU runs; only snapshots of a run that still flows then).  Writes ``OUT/gas_criterion.json`` and prints a table.
"""

import argparse
import ast
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane.analysis import (VelocityCorrelation, flow_stop_time, point_energy_balance,  # noqa: E402
                               species_demixing, transverse_coherence)
from warplane.sweep import StatePoint, point_result  # noqa: E402

HERE = Path(__file__).resolve().parent
CELLS = (1.0, 2.0, 4.0)
BLOCK = 10
R_SHELL = 1.5


def _coherence(frames, cell):
    """kappa of all frames, its null error, and the block error from blocks of BLOCK frames."""
    c = transverse_coherence(frames, cell_size=cell)
    blocks = [transverse_coherence(frames[i:i + BLOCK], cell_size=cell).coherence
              for i in range(0, len(frames) - BLOCK + 1, BLOCK)]
    block_err = float(np.std(blocks, ddof=1) / math.sqrt(len(blocks))) if len(blocks) > 1 else None
    return {"kappa": c.coherence, "null_error": c.null_error, "block_error": block_err,
            "variance_ratio": c.variance_ratio, "gas_variance_ratio": c.gas_variance_ratio, "frames": c.n_frames}


def analyse_run(path):
    z = np.load(path)
    params = wl.Params.from_dict(ast.literal_eval(str(z["params"])))
    seed = int(z["seed"])
    series = {k[len("series__"):]: z[k] for k in z.files if k.startswith("series__")}
    series["step"] = series["step"].astype(np.int64)
    species = z["species"]
    frames = [wl.Snapshot(x, v, species, params.L, t) for t, x, v in
              zip(z["frame_time"], z["frame_positions"], z["frame_velocities"])]
    average_from = float(z["frame_time"][0])
    corr = VelocityCorrelation(cell_size=2.0)
    for s in frames:
        corr.accumulate(s)
    res = point_result(StatePoint(params, seed), series, average_from, corr)
    out = {k: res[k] for k in ("key", "V0", "friction_ratio", "L", "N", "seed", "t_end", "average_from",
                               "order_parameter", "order_parameter_std", "flow", "temperature_x", "temperature_y",
                               "cyy_first_zero_x", "cyy_first_zero_y", "flow_stopped_at", "phase")}
    out.update({f"energy_{k}": v for k, v in point_energy_balance(series, params, average_from).items()})
    out["frames_from"] = "run_gas_criterion.py (float64, CPU)"
    out["wall_seconds"] = float(z["wall_seconds"])
    if res["flow_stopped_at"] is not None:          # only the frames before the stop
        frames = [s for s in frames if s.time < res["flow_stopped_at"] - 50.0]
    out["coherence"] = {repr(c): _coherence(frames, c) for c in CELLS} if len(frames) >= 2 else None
    out["demixing"] = _demixing(frames) if len(frames) >= 2 else None
    return out


def _demixing(frames):
    """psi (``analysis.SpeciesDemixing``, first shell r < 1.5 sigma) over the frames, with its block error."""
    d = species_demixing(frames, r_shell=R_SHELL)
    return {"psi": d.demixing, "block_error": d.block_error(BLOCK), "same_fraction": d.same_fraction,
            "random_fraction": d.random_fraction, "frames": d.n_frames}


def analyse_long(path):
    """kappa at L = 80 from the stored snapshots of the t = 10^4 figure-point runs (flowing ones only)."""
    z = np.load(path)
    t, ud = z["time"], z["drift_velocity"]
    scalars = Path(path).with_suffix(".json")
    phase_of = {}
    if scalars.is_file():
        phase_of = {(r["V0"], r["friction_ratio"], r["seed"]): r["phase"] for r in json.loads(scalars.read_text())}
    rows = []
    for i in range(len(z["V0"])):
        V0 = float(z["V0"][i])
        frames = []
        for j, ts in enumerate(z["snapshot_time"]):
            if ts < 2000:
                continue
            k = np.searchsorted(t, ts)
            recent = ud[max(0, k - 50):k + 1, i] / V0
            if np.mean(recent) < 0.01:                   # stopped (jammed) by then
                continue
            frames.append(wl.Snapshot(z["positions"][j, i], z["velocities"][j, i], z["species"][i], float(z["L"]), ts))
        row = {"V0": V0, "friction_ratio": float(z["friction_ratio"][i]), "L": float(z["L"]), "seed": int(z["seed"][i]),
               "snapshot_times": [float(s.time) for s in frames], "frames_from": "long_points_t10000.npz (float32, GPU)"}
        params = wl.Params(L=float(z["L"]), V0=V0, friction_ratio=row["friction_ratio"], ax=float(z["ax"]))
        series = {k: z[k][:, i] for k in ("kinetic_energy_x", "kinetic_energy_y", "drift_velocity")}
        series["time"] = t
        stop = flow_stop_time(t, ud[:, i], V0)
        row.update(flow_stopped_at=None if math.isnan(stop) else stop, t_end=float(t[-1]), average_from=5000.0,
                   flow=float(np.mean(ud[t >= 5000.0, i]) / V0),
                   phase=phase_of.get((V0, row["friction_ratio"], row["seed"])))
        row.update({f"energy_{k}": v for k, v in point_energy_balance(series, params, 5000.0).items()})
        row["coherence"] = ({repr(c): {k: v for k, v in _coherence(frames, c).items() if k != "block_error"}
                             for c in CELLS} if frames else None)
        row["demixing"] = ({k: v for k, v in _demixing(frames).items() if k != "block_error"} if frames else None)
        rows.append(row)
    return rows


def table(rows):
    print("| L | (V0, a_y/a_x) | seed | window (frames) | phase | Phi | u_d/V0 | T_x | T_y | Q_ex,y/Q_ex | x_c | kappa(1) | kappa(2) +- null, block | kappa(4) | V_c^2/v^2 (2) [gas] | psi +- block |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        c = r.get("coherence")
        if not c:
            continue
        k1, k2, k4 = c["1.0"], c["2.0"], c["4.0"]
        be = k2.get("block_error")
        fmt = (lambda x, f="{:.3f}": "–" if x is None else f.format(x))
        print(f"| {r['L']:g} | ({r['V0']:g}, {r['friction_ratio']:g}) | {r['seed']} | "
              f"{r['average_from']:g}-{r['t_end']:g} ({k2['frames']}) | {r.get('phase', '–')} | "
              f"{fmt(r.get('order_parameter'))} | {fmt(r.get('flow'))} | {fmt(r.get('temperature_x'), '{:.2f}')} | "
              f"{fmt(r.get('temperature_y'), '{:.2f}')} | {fmt(r.get('energy_excess_share_y'))} | "
              f"{fmt(r.get('cyy_first_zero_x'), '{:.1f}')} | {k1['kappa']:.3f} | "
              f"{k2['kappa']:.3f} ± {k2['null_error']:.3f}, {fmt(be)} | {k4['kappa']:.3f} | "
              f"{k2['variance_ratio']:.3f} [{k2['gas_variance_ratio']:.3f}] | {_psi(r.get('demixing'))} |")


def _psi(d):
    if not d:
        return "–"
    be = d.get("block_error")
    return f"{d['psi']:.3f}" + (f" ± {be:.3f}" if be is not None else "")


def energy_table(rows):
    print("| L | (V0, a_y/a_x) | seed | phase | window | W'/N | Q'_hk/N | Q'_ex/N | Q'_ex,x/N | Q'_ex,y/N | Q'_ex,y/Q'_ex | dE/dt/N |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r.get("energy_work_rate") is None:
            continue
        f = (lambda x: "–" if x is None else f"{x:.3f}")
        stop = f", stops {r['flow_stopped_at']:.0f}" if r.get("flow_stopped_at") else ""
        print(f"| {r['L']:g} | ({r['V0']:g}, {r['friction_ratio']:g}) | {r['seed']} | {r.get('phase')} | "
              f"{r['average_from']:g}-{r['t_end']:g}{stop} | {f(r['energy_work_rate'])} | {f(r['energy_housekeeping_rate'])} | "
              f"{f(r['energy_excess_rate'])} | {f(r['energy_excess_rate_x'])} | {f(r['energy_excess_rate_y'])} | "
              f"{f(r['energy_excess_share_y'])} | {f(r['energy_energy_drift'])} |")


def figure(rows, path):
    """Left: kappa (2 sigma cells) per run against L, by state point; middle: the demixing psi the
    same way; right: W' split into Q'_hk, Q'_ex,x, Q'_ex,y (per particle, normalized by W') per run,
    labelled by phase."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, m, b) = plt.subplots(1, 3, figsize=(14, 3.8), layout="constrained",
                                  gridspec_kw={"width_ratios": [1, 1, 1.3]})
    pts = sorted({(r["V0"], r["friction_ratio"]) for r in rows if r.get("coherence")})
    measures = [(a, lambda r: r.get("coherence") and r["coherence"]["2.0"]["kappa"],
                 lambda r: r["coherence"]["2.0"].get("block_error") or r["coherence"]["2.0"]["null_error"],
                 r"transverse coherence $\kappa$ (2$\sigma$ cells)"),
                (m, lambda r: r.get("demixing") and r["demixing"]["psi"],
                 lambda r: r["demixing"].get("block_error") or 0.0, r"demixing $\psi$ (first shell)")]
    for ax, value, error, label in measures:
        for k, (V0, ratio) in enumerate(pts):
            rs = [r for r in rows if (r["V0"], r["friction_ratio"]) == (V0, ratio) and value(r) is not None]
            if not rs:
                continue
            L = np.array([r["L"] for r in rs]) * (1 + 0.02 * (k - len(pts) / 2))
            val = [value(r) for r in rs]
            h = ax.errorbar(L, val, yerr=[error(r) for r in rs], fmt="o", ms=4, capsize=2,
                            label=f"({V0:g}, {ratio:g})")
            Ls = sorted({r["L"] for r in rs})
            if len(Ls) > 1:       # a line through the mean over seeds at each L
                ax.plot(Ls, [np.mean([kk for r, kk in zip(rs, val) if r["L"] == v]) for v in Ls], "-",
                        color=h[0].get_color(), lw=1)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_xscale("log")
        ax.set_xticks([20, 40, 80], ["20", "40", "80"])
        ax.minorticks_off()
        ax.set_xlabel("L")
        ax.set_ylabel(label)
    a.legend(title=r"($V_0$, $a_y/a_x$)", fontsize=7, title_fontsize=7, ncol=2, frameon=False)
    er = [r for r in rows if r.get("energy_work_rate")]
    x = np.arange(len(er))
    w = np.array([r["energy_work_rate"] for r in er])
    hk = np.array([r["energy_housekeeping_rate"] for r in er]) / w
    ex = np.array([r["energy_excess_rate_x"] for r in er]) / w
    ey = np.array([r["energy_excess_rate_y"] for r in er]) / w
    b.bar(x, hk, color="#08306b", label=r"$\dot Q_{hk}$")
    b.bar(x, ex, bottom=hk, color="#fd8d3c", label=r"$\dot Q_{ex,x}$")
    b.bar(x, ey, bottom=hk + ex, color="#74c476", label=r"$\dot Q_{ex,y}$")
    b.set_xticks(x, [f"L{r['L']:g} ({r['V0']:g},{r['friction_ratio']:g}) s{r['seed']}\n{r.get('phase') or ''}"
                     for r in er], rotation=90, fontsize=6)
    b.set_ylabel(r"share of $\dot W$ (window mean)")
    b.legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.savefig(path, dpi=100)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scratch", nargs="+", help="--out folders of run_gas_criterion.py")
    ap.add_argument("--long", default=str(HERE / "results" / "long_points_t10000.npz"),
                    help="long_points_t10000.npz for the L = 80 values ('' to skip)")
    ap.add_argument("--out", default=str(HERE / "results" / "gas_criterion"))
    ap.add_argument("--figure", default=str(HERE / "gas_criterion.png"), help="'' for none")
    a = ap.parse_args(argv)
    rows = [analyse_run(p) for d in a.scratch for p in sorted(Path(d).glob("V0=*.npz"))
            if not p.name.endswith((".part.npz", ".ckpt.npz"))]
    rows.sort(key=lambda r: (r["L"], r["friction_ratio"], r["V0"], r["seed"]))
    long_rows = analyse_long(a.long) if a.long else []
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "gas_criterion.json").write_text(json.dumps({"runs": rows, "long_points_L80": long_rows}, indent=1) + "\n")
    table(rows + long_rows)
    print()
    energy_table(rows + long_rows)
    if a.figure:
        figure(rows + long_rows, a.figure)
        print(f"wrote {a.figure} ({os.path.getsize(a.figure) / 1e3:.0f} kB)")
    return rows, long_rows


if __name__ == "__main__":
    main()
