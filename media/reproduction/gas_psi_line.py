"""Where the gas-like criterion psi < 0.1 holds, from stored results only:

(a) psi along a_y/a_x = 0 and 0.1 against V0 at L = 80 -- the t = 10^4 diagram's per-point seeds 2
    and 3 (``results/diagram_pp_t10000``, V0 <= 10, float32 GPU), the gas sweep's V0 = 20 batch
    (``results/diagram_gas_t10000``, float32 GPU) and the float64 CPU runs to t = 2000
    (``results/gas_criterion/*/gas_criterion.json``);
(b) psi against the box side L at (V0, a_y/a_x) = (20, 0) and (20, 0.1) (CPU and GPU runs alike);
(c) the gas sweep's rows V0 = 12.5, 15 and 20 at L = 80 against a_y/a_x, from the runs averaged over
    5000 <= t <= 10^4 only (GPU float32 sweep points and float64 CPU runs continued to t = 10^4).

    python media/reproduction/gas_psi_line.py [--output media/reproduction/gas_psi_line.png] [--json FILE]
        [--results media/reproduction/results]

Prints the points it draws (and writes them to --json); runs that do not flow (jammed, no-flow) are
drawn open and left out of the fit of (b).
"""

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from warplane.analysis import FLOWING_PHASES as FLOWING, GAS_DEMIXING_MAX  # noqa: E402
from stored import load_points  # noqa: E402

HERE = Path(__file__).resolve().parent
ROWS = {12.5: "C1", 15.0: "C2", 20.0: "C0"}   # the V0 rows of sweeps/diagram_gas_t10000.toml: colours
RES = HERE / "results"


def sweep_points(res, directory, source):
    """Points of a stored sweep with psi: dicts of L, V0, ratio, seed, psi, error, phase, source."""
    out = []
    for d in load_points(res / directory):
        if d.get("species_demixing") is None:
            continue
        out.append(dict(L=d["L"], V0=d["V0"], ratio=d["friction_ratio"], seed=d["seed"],
                        psi=d["species_demixing"], error=d.get("species_demixing_error"),
                        phase=d["phase"], source=source, window=f"{d['average_from']:g}-{d['t_end']:g}"))
    return out


def criterion_runs(res):
    """The float64 CPU runs of run_gas_criterion.py stored under results/gas_criterion/."""
    out = []
    for f in sorted((res / "gas_criterion").glob("*/gas_criterion.json")):
        for r in json.loads(f.read_text()).get("runs", []):
            if "demixing" not in r:
                continue
            out.append(dict(L=r["L"], V0=r["V0"], ratio=r["friction_ratio"], seed=r["seed"],
                            psi=r["demixing"]["psi"], error=r["demixing"].get("block_error"),
                            phase=r["phase"], source=f"CPU float64 ({f.parent.name})",
                            window=f"{r['average_from']:g}-{r['t_end']:g}"))
    return out


def draw_by_source(ax, pts, x, color, label):
    """psi of ``pts`` against ``p[x]`` on ``ax``: GPU runs as circles, CPU runs as squares, filled where the
    run flows and open where it does not (jammed, no flow)."""
    for which, marker in (("GPU", "o"), ("CPU", "s")):
        for flowing in (True, False):
            q = [p for p in pts if p["source"].startswith(which) and (p["phase"] in FLOWING) == flowing]
            if q:
                ax.errorbar([p[x] for p in q], [p["psi"] for p in q], yerr=[p["error"] or 0 for p in q],
                            fmt=marker, mfc=color if flowing else "none", mec=color, ecolor=color, ms=5, capsize=2,
                            label=f"{label}, {which}" + ("" if flowing else " (not flowing)"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", default=str(HERE / "gas_psi_line.png"))
    ap.add_argument("--json", default=None, help="default: RESULTS/gas_criterion/gas_psi_line.json")
    ap.add_argument("--results", default=str(RES))
    a = ap.parse_args(argv)
    res = Path(a.results)
    gpu = (sweep_points(res, "diagram_pp_t10000", "GPU float32 t=10^4 (diagram, per-point seeds)")
           + sweep_points(res, "diagram_gas_t10000", "GPU float32 t=10^4 (gas sweep)"))
    cpu = criterion_runs(res)
    line = [p for p in gpu + cpu if p["L"] == 80.0 and p["ratio"] in (0.0, 0.1)]
    box = [p for p in gpu + cpu if p["V0"] == 20.0 and p["ratio"] in (0.0, 0.1)]
    rows = [p for p in gpu + cpu if p["L"] == 80.0 and p["V0"] in ROWS and p["window"] == "5000-10000"]
    for title, pts in (("psi along a_y/a_x = 0, 0.1 at L = 80", line), ("psi against L at V0 = 20", box),
                       ("the rows V0 = 12.5, 15, 20 at L = 80, window 5000-10^4", rows)):
        print(title)
        for p in sorted(pts, key=lambda p: (p["ratio"], p["V0"], p["L"], p["seed"])):
            err = f" +- {p['error']:.3f}" if p["error"] is not None else ""
            print(f"  L {p['L']:5.0f} ({p['V0']:g}, {p['ratio']:g}) seed {p['seed']} {p['phase']:10s} "
                  f"psi {p['psi']:.3f}{err}  window {p['window']}  {p['source']}")
    fits = {}
    for ratio in (0.0, 0.1):
        pts = [p for p in box if p["ratio"] == ratio and p["phase"] in FLOWING]
        if len({p["L"] for p in pts}) >= 3:
            slope, icpt = np.polyfit([p["L"] for p in pts], [p["psi"] for p in pts], 1)
            fits[ratio] = dict(slope=float(slope), intercept=float(icpt),
                               L_at_threshold=float((GAS_DEMIXING_MAX - icpt) / slope) if slope > 0 else None,
                               runs=len(pts))
            print(f"fit at (20, {ratio:g}): psi = {icpt:.4f} + {slope:.5f} L over {len(pts)} runs; "
                  f"psi = {GAS_DEMIXING_MAX} at L = {fits[ratio]['L_at_threshold']:.0f}")
    out_json = Path(a.json) if a.json else res / "gas_criterion" / "gas_psi_line.json"
    out_json.write_text(json.dumps({"threshold": GAS_DEMIXING_MAX, "line_L80": line, "box_V20": box,
                                        "fits_psi_against_L": fits, "rows_L80_t10000": rows}, indent=1))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(14.4, 3.8), constrained_layout=True)
    style = {0.0: dict(color="C0"), 0.1: dict(color="C3")}
    for ratio in (0.0, 0.1):
        draw_by_source(ax1, [p for p in line if p["ratio"] == ratio], "V0", style[ratio]["color"],
                       f"a_y/a_x = {ratio:g}")
        for which, marker in (("GPU", "o"), ("CPU", "s")):
            q = [p for p in box if p["ratio"] == ratio and p["source"].startswith(which)]
            if q:
                ax2.errorbar([p["L"] for p in q], [p["psi"] for p in q], yerr=[p["error"] or 0 for p in q],
                             fmt=marker, color=style[ratio]["color"], ms=5, capsize=2,
                             label=f"(20, {ratio:g}), {which}")
        if ratio in fits:
            Ls = np.linspace(0, 260, 2)
            ax2.plot(Ls, fits[ratio]["intercept"] + fits[ratio]["slope"] * Ls, "--", color=style[ratio]["color"], lw=0.8)
    for V0, color in ROWS.items():
        draw_by_source(ax3, [p for p in rows if p["V0"] == V0], "ratio", color, f"V0 = {V0:g}")
    for ax in (ax1, ax2, ax3):
        ax.axhline(GAS_DEMIXING_MAX, color="k", lw=0.8, ls=":")
        ax.set_ylabel("species demixing psi")
        ax.legend(fontsize=7)
    ax1.set_xlabel("V0 (L = 80)")
    ax1.set_title("psi < 0.1: gas-like (a crossover, no gap)", fontsize=9)
    ax2.set_xlabel("box side L")
    ax2.set_xlim(0, 260)
    ax2.set_ylim(0, 0.16)
    ax2.set_title("V0 = 20: psi grows with the box", fontsize=9)
    ax3.set_xlabel("a_y/a_x (L = 80)")
    ax3.set_title("rows at t = 10^4 (window 5000-10^4)", fontsize=9)
    fig.savefig(a.output, dpi=110)
    print("wrote", a.output, "and", out_json)


if __name__ == "__main__":
    main()
