"""Box size: arrest statistics, Phi and C_yy's first zeros of (5, 0.2) and (4, 0) against L (docs/reproduction.md).

    python media/reproduction/box_size.py [--figure PNG] [--summary JSON]

Reads the packed sweeps (pack_sweep.py) of the two points at L = 80 (``results/arrest_t10000``, the
float32 seeds), L = 120 (``results/box_L120_t10000``) and L = 160 (``results/box_L160_t10000``), all
float32 to t = 10^4 with the averages over 5000 <= t <= 10^4, and, where stored, L = 320 and 640
(``results/box_L{320,640}_t20000``: run_large_box.py, to t = 2x10^4, the averages over its second half), and per (V0, a_y/a_x, L) gives what
arrest_statistics.py gives per state point (stop fraction with its 95 % Wilson interval, the stop
times, the constant-hazard lifetime, the averages over the seeds that flow to the end), plus

* x_c / L and y_c / L: a length of the flow keeps x_c fixed as L grows; a length set by the box keeps
  x_c / L fixed;
* Fisher's exact test of equal stop fractions between the smallest and the largest box;
* the slope of each average against L over the three boxes (least squares on the seed means,
  weighted by 1/sem^2) with its standard error, to test "no systematic change with L".

Prints a table last; writes the summary JSON and the figure.
"""

import argparse
import json
import math
import os
import sys
from collections import defaultdict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import arrest_statistics as ars  # noqa: E402

RESULTS = os.path.join(HERE, "results")
SOURCES = {80.0: "arrest_t10000", 120.0: "box_L120_t10000", 160.0: "box_L160_t10000"}
#: The large boxes (run_large_box.py: t = 2x10^4, the averages over its second half), where stored.
LARGE = {320.0: "box_L320_t20000", 640.0: "box_L640_t20000"}
POINTS = ((5.0, 0.2), (4.0, 0.0))
QUANTITIES = ("order_parameter", "drift_velocity", "temperature_x", "temperature_y", "cyy_first_zero_x",
              "cyy_first_zero_y")


def load(sources: dict = SOURCES, results: str = RESULTS, precision: str = "float32") -> dict:
    """{(V0, friction_ratio, L): [point dicts]} of the figure points in ``POINTS`` of each packed sweep."""
    groups = defaultdict(list)
    for L, folder in sorted(sources.items()):
        for (V0, fr, prec), pts in ars.load(os.path.join(results, folder)).items():
            if prec != precision or (V0, fr) not in POINTS:
                continue
            for p in pts:
                if p["L"] != L:
                    raise SystemExit(f"box_size: {p['key']} in {folder} has L = {p['L']}, expected {L}")
                groups[(V0, fr, L)].append(p)
    return groups


def weighted_slope(x, y, sem) -> tuple[float, float]:
    """Least-squares slope of y against x with weights 1/sem^2, and its standard error; (nan, nan)
    with fewer than three finite points."""
    x, y, s = (np.asarray(a, dtype=float) for a in (x, y, sem))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(s) & (s > 0)
    if ok.sum() < 3:
        return float("nan"), float("nan")
    x, y, w = x[ok], y[ok], 1.0 / s[ok] ** 2
    xm = np.sum(w * x) / np.sum(w)
    sxx = np.sum(w * (x - xm) ** 2)
    slope = np.sum(w * (x - xm) * (y - np.sum(w * y) / np.sum(w))) / sxx
    return float(slope), float(1.0 / math.sqrt(sxx))


def summarise(groups: dict) -> dict:
    rows = []
    for (V0, fr, L), pts in sorted(groups.items()):
        (row,) = ars.summarise({(V0, fr, "float32"): pts})
        row["L"] = L
        row["N"] = pts[0]["N"]
        for key in ("cyy_first_zero_x", "cyy_first_zero_y"):
            d = row[key]
            row[key + "_over_L"] = {"mean": d["mean"] / L, "sem": d["sem"] / L, "n": d["n"]}
        rows.append(row)
    trends = []
    for V0, fr in POINTS:
        sel = sorted((r for r in rows if (r["V0"], r["friction_ratio"]) == (V0, fr)), key=lambda r: r["L"])
        if len(sel) < 2:
            continue
        a, b = sel[0], sel[-1]
        t = {"V0": V0, "friction_ratio": fr, "L": [r["L"] for r in sel],
             "fisher_p_stop_fraction_smallest_vs_largest": ars.fisher_exact(
                 a["stopped"], a["runs"] - a["stopped"], b["stopped"], b["runs"] - b["stopped"])}
        for key in QUANTITIES + ("cyy_first_zero_x_over_L", "cyy_first_zero_y_over_L"):
            slope, err = weighted_slope([r["L"] for r in sel], [r[key]["mean"] for r in sel],
                                        [r[key]["sem"] for r in sel])
            t[key] = {"slope_per_sigma": slope, "slope_sem": err,
                      "z": slope / err if err and math.isfinite(err) else float("nan")}
        trends.append(t)
    return {"rows": rows, "trends": trends}


def table(summary: dict) -> str:
    def ms(d, f="{:.3f}"):
        return "–" if not d["n"] else (f.format(d["mean"]) + (f" ± {f.format(d['sem'])}" if d["n"] > 1 else ""))

    lines = ["| (V0, a_y/a_x) | L | N | runs | stopped | fraction (95 % CI) | stop times | Phi | u_d/V0 | T_y | "
             "x_c | y_c | x_c/L | y_c/L |", "|---|---:|---:|---:|---:|---|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        lo, hi = r["stopped_ci95"]
        lines.append(
            f"| ({r['V0']:g}, {r['friction_ratio']:g}) | {r['L']:g} | {r['N']} | {r['runs']} | {r['stopped']} | "
            f"{r['stopped_fraction']:.2f} ({lo:.2f}–{hi:.2f}) | "
            f"{', '.join(f'{s:.0f}' for s in r['stop_times']) or '–'} | {ms(r['order_parameter'])} | "
            f"{ms(r['drift_velocity'])} | {ms(r['temperature_y'], '{:.2f}')} | "
            f"{ms(r['cyy_first_zero_x'], '{:.1f}')} | {ms(r['cyy_first_zero_y'], '{:.1f}')} | "
            f"{ms(r['cyy_first_zero_x_over_L'])} | {ms(r['cyy_first_zero_y_over_L'])} |")
    lines += ["", "| (V0, a_y/a_x) | Fisher p (stop fraction, L = 80 vs 160) | d/dL of Phi | u_d/V0 | x_c | y_c | "
              "x_c/L | y_c/L | (slope ± s.e. per σ, z) |", "|---|---|---|---|---|---|---|---|---|"]

    def sl(d, scale=1.0, f="{:.2g}"):
        if not math.isfinite(d["slope_per_sigma"]):
            return "–"
        return f"{f.format(d['slope_per_sigma'] * scale)} ± {f.format(d['slope_sem'] * scale)} (z = {d['z']:.1f})"

    for t in summary["trends"]:
        lines.append(f"| ({t['V0']:g}, {t['friction_ratio']:g}) | {t['fisher_p_stop_fraction_smallest_vs_largest']:.3f} | "
                     f"{sl(t['order_parameter'])} | {sl(t['drift_velocity'])} | {sl(t['cyy_first_zero_x'])} | "
                     f"{sl(t['cyy_first_zero_y'])} | {sl(t['cyy_first_zero_x_over_L'])} | "
                     f"{sl(t['cyy_first_zero_y_over_L'])} | |")
    return "\n".join(lines)


def figure(summary: dict, groups: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8), constrained_layout=True)
    a, b, c, d = axes
    t = np.linspace(0, 10_000, 1001)
    for i, (V0, fr) in enumerate(POINTS):
        sel = sorted((r for r in summary["rows"] if (r["V0"], r["friction_ratio"]) == (V0, fr)), key=lambda r: r["L"])
        Ls = np.array([r["L"] for r in sel])
        lab = f"({V0:g}, {fr:g})"
        for j, r in enumerate(sel):
            s = [1 - np.sum(np.array(r["stop_times"]) <= x) / r["runs"] for x in t]
            a.step(t, s, where="post", color=f"C{i}", lw=1.0 + 0.7 * j, alpha=0.45 + 0.25 * j,
                   label=f"{lab}, L = {r['L']:g}")
        frac = np.array([r["stopped_fraction"] for r in sel])
        ci = np.array([r["stopped_ci95"] for r in sel])
        b.errorbar(Ls + 2 * i, frac, yerr=[frac - ci[:, 0], ci[:, 1] - frac], fmt="o-", color=f"C{i}", capsize=3,
                   label=lab)
        phi = [r["order_parameter"] for r in sel]
        c.errorbar(Ls + 2 * i, [p["mean"] for p in phi], yerr=[p["sem"] for p in phi], fmt="o-", color=f"C{i}",
                   capsize=3, label=lab)
        for key, mk in (("cyy_first_zero_x", "o"), ("cyy_first_zero_y", "s")):
            v = [r[key] for r in sel]
            d.errorbar(Ls + 2 * i, [p["mean"] for p in v], yerr=[p["sem"] for p in v], fmt=mk + "-", color=f"C{i}",
                       capsize=3, mfc="white" if key.endswith("y") else None,
                       label=f"{lab} {'x_c' if key.endswith('x') else 'y_c'}")
    Lr = np.array([70.0, 170.0])
    d.plot(Lr, 0.2 * Lr, "k:", lw=0.8, label="0.2 L, 0.35 L")
    d.plot(Lr, 0.35 * Lr, "k:", lw=0.8)
    a.set(xlabel="t", ylabel="S(t): fraction still flowing", ylim=(-0.02, 1.02), title="survival (float32)")
    a.legend(fontsize=7, loc="lower left")
    b.set(xlabel="L (σ)", ylabel="fraction stopped by t = 10^4", ylim=(-0.02, 1.02),
          title="arrest (95 % Wilson)")
    b.legend(fontsize=8)
    c.set(xlabel="L (σ)", ylabel="Φ (flowing seeds, 5000 ≤ t ≤ 10^4)", title="order parameter")
    c.legend(fontsize=8)
    d.set(xlabel="L (σ)", ylabel="first zero of C_yy (σ)", title="C_yy's first zeros")
    d.legend(fontsize=7, ncol=2)
    fig.savefig(path + ".part.png", dpi=100)
    os.replace(path + ".part.png", path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=RESULTS)
    ap.add_argument("--figure", default=os.path.join(HERE, "box_size_t10000.png"))
    ap.add_argument("--summary", default=os.path.join(RESULTS, "box_size_t10000.json"))
    args = ap.parse_args(argv)
    sources = dict(SOURCES, **{L: f for L, f in LARGE.items() if os.path.isdir(os.path.join(args.results, f))})
    groups = load(sources, results=args.results)
    summary = summarise(groups)
    with open(args.summary + ".part", "w") as fh:
        json.dump(summary, fh, indent=1)
    os.replace(args.summary + ".part", args.summary)
    if args.figure:
        figure(summary, groups, args.figure)
    print(table(summary))


if __name__ == "__main__":
    main()
