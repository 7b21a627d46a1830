"""Arrest statistics of the figure points: how often and when the flow stops (docs/reproduction.md).

    python media/reproduction/arrest_statistics.py [RESULTS_DIR] [--figure PNG] [--summary JSON]

RESULTS_DIR (default media/reproduction/results/arrest_t10000) holds packed sweeps (pack_sweep.py):
``*/points.json`` (or a sweep directory's ``*/points/*.json``) with each run's ``flow_stopped_at`` (analysis.flow_stop_time on the full series:
the first time after which u_d / V0, averaged over the preceding 50 time units, stays below
FLOW_MIN = 0.01 to the end of the run; NaN/null when it flows to the end) and ``*/series.npz``
(Phi, Phi_y, u_d, thinned).  Per state point and precision it computes

* the fraction of runs that stop flowing by t_end, with its 95 % Wilson interval;
* the survival curve of the flowing state S(t) = fraction of runs still flowing at t (from t = 0:
  no run here stops before t = 50, so the start-up exclusion of flow_stop_time changes nothing);
* the constant-hazard estimate of the flowing state's lifetime, tau = (total flowing time) / (stops),
  with the exact 95 % interval of a Poisson count (chi-square), which is meaningful if stops are
  memoryless (the survival curve shows whether they are);
* the paper's averages over 5000 <= t <= t_end with their standard errors over the seeds that still
  flow at t_end (Phi, u_d / V0, T_x, T_y, C_yy's first zeros x_c, y_c);
* float32 against float64: the two-sided Fisher exact test of equal stop fractions.

Prints a table last; writes the summary JSON and the figure.
"""

import argparse
import glob
import json
import math
import os
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from stored import is_sweep_folder, load_points  # noqa: E402
DEFAULT = os.path.join(HERE, "results", "arrest_t10000")
AVERAGES = ("order_parameter", "drift_velocity", "temperature_x", "temperature_y", "cyy_first_zero_x",
            "cyy_first_zero_y")


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial fraction k / n."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def _chi2_ppf(q: float, dof: float) -> float:
    """Quantile of the chi-square distribution (bisection on the regularised lower gamma function)."""
    from math import exp, lgamma, log

    def cdf(x):  # P(dof/2, x/2) by its series
        a, y = dof / 2.0, x / 2.0
        if y <= 0:
            return 0.0
        term = total = 1.0 / a
        k = 1
        while term > 1e-15 * total and k < 10_000:
            term *= y / (a + k)
            total += term
            k += 1
        return total * exp(-y + a * log(y) - lgamma(a))

    lo, hi = 0.0, max(10.0, 10 * dof)
    while cdf(hi) < q:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < q else (lo, mid)
    return 0.5 * (lo + hi)


def lifetime(stops: list[float], n: int, t0: float, t_end: float) -> dict:
    """Constant-hazard lifetime of the flowing state: exposure / stops, with the exact 95 % interval
    of the Poisson count (Garwood): tau in [2 T / chi2(0.975, 2k + 2), 2 T / chi2(0.025, 2k)]."""
    k = len(stops)
    exposure = sum(s - t0 for s in stops) + (n - k) * (t_end - t0)
    out = {"stops": k, "exposure": exposure}
    out["tau"] = exposure / k if k else float("inf")
    out["tau_low"] = 2 * exposure / _chi2_ppf(0.975, 2 * k + 2)
    out["tau_high"] = 2 * exposure / _chi2_ppf(0.025, 2 * k) if k else float("inf")
    return out


def fisher_exact(a: int, b: int, c: int, d: int) -> float:
    """Two-sided Fisher exact test of the 2x2 table [[a, b], [c, d]] (sum of the probabilities of
    tables at most as likely as the observed one, margins fixed)."""
    r1, c1, n = a + b, a + c, a + b + c + d

    def p(x):
        return math.comb(r1, x) * math.comb(n - r1, c1 - x) / math.comb(n, c1)

    p0 = p(a)
    return min(1.0, sum(p(x) for x in range(max(0, c1 - (n - r1)), min(r1, c1) + 1) if p(x) <= p0 * (1 + 1e-9)))


def load(results_dir: str) -> dict:
    """{(V0, friction_ratio, precision): [point dicts]} of every packed sweep under results_dir."""
    groups = defaultdict(list)
    for d in sorted(Path(results_dir).iterdir()) if os.path.isdir(results_dir) else []:
        if not is_sweep_folder(d):
            continue
        for p in load_points(d):
            p["sweep"] = d.name          # float32 and float64 share keys
            groups[(p["V0"], p["friction_ratio"], p["precision"])].append(p)
    if not groups:
        raise SystemExit(f"arrest_statistics: no stored points under {results_dir}/*/ (points.json or points/)")
    return groups


def series(results_dir: str) -> dict:
    """{(sweep folder, series key): array} of every packed sweep under results_dir."""
    out = {}
    for f in glob.glob(os.path.join(results_dir, "*", "series.npz")):
        sweep = os.path.basename(os.path.dirname(f))
        with np.load(f) as s:
            out.update({(sweep, k): s[k] for k in s.files})
    return out


def summarise(groups: dict, t0: float = 50.0) -> list[dict]:
    rows = []
    for (V0, fr, prec), pts in sorted(groups.items()):
        t_end = pts[0]["t_end"]
        stops = sorted(p["flow_stopped_at"] for p in pts if p["flow_stopped_at"] is not None)
        n, k = len(pts), len(stops)
        flowing = [p for p in pts if p["flow_stopped_at"] is None and p["phase"] != "jammed"]
        row = {"V0": V0, "friction_ratio": fr, "precision": prec, "runs": n, "stopped": k,
               "stopped_fraction": k / n, "stopped_ci95": wilson(k, n), "stop_times": stops,
               "seeds": sorted(p["seed"] for p in pts), "t_end": t_end,
               "phases": {ph: sum(p["phase"] == ph for p in pts) for ph in sorted({p["phase"] for p in pts})},
               "lifetime": lifetime(stops, n, t0, t_end), "flowing_runs": len(flowing)}
        for key in AVERAGES:
            vals = np.array([p[key] / (V0 if key == "drift_velocity" else 1.0) for p in flowing], dtype=float)
            vals = vals[np.isfinite(vals)]
            row[key] = {"mean": float(vals.mean()) if vals.size else float("nan"),
                        "sem": float(vals.std(ddof=1) / math.sqrt(vals.size)) if vals.size > 1 else float("nan"),
                        "n": int(vals.size)}
        rows.append(row)
    by = {(r["V0"], r["friction_ratio"], r["precision"]): r for r in rows}
    for r in rows:
        other = by.get((r["V0"], r["friction_ratio"], "float64"))
        if r["precision"] == "float32" and other is not None:
            r["fisher_p_vs_float64"] = fisher_exact(r["stopped"], r["runs"] - r["stopped"],
                                                    other["stopped"], other["runs"] - other["stopped"])
    return rows


def figure(rows: list[dict], groups: dict, ser: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    colours = {}
    t = np.linspace(0, max(r["t_end"] for r in rows), 1001)
    for r in rows:
        lab = f"({r['V0']:g}, {r['friction_ratio']:g})"
        c = colours.setdefault(lab, f"C{len(colours)}")
        s = np.array([1 - np.sum(np.array(r["stop_times"]) <= x) / r["runs"] for x in t])
        if r["precision"] == "float32":
            lo_hi = np.array([wilson(int(round((1 - v) * r["runs"])), r["runs"]) for v in s])
            a.fill_between(t, 1 - lo_hi[:, 1], 1 - lo_hi[:, 0], color=c, alpha=0.12, step="post", lw=0)
            a.step(t, s, where="post", color=c, lw=2, label=f"{lab}, float32, {r['runs']} seeds")
        else:
            a.step(t, s, where="post", color=c, lw=1.2, ls="--", label=f"{lab}, float64, {r['runs']} seeds")
    a.set(xlabel="t", ylabel="S(t): fraction of runs still flowing", ylim=(-0.02, 1.02),
          title="survival of the flowing state, L = 80 (95 % Wilson band, float32)")
    a.legend(fontsize=8, loc="lower left")
    pts = sorted(groups.get((5.0, 0.2, "float32"), []), key=lambda p: p["seed"])
    for p in sorted(pts, key=lambda p: p["flow_stopped_at"] is not None):   # stopped runs drawn on top
        k = p["key"]
        tt, ud = ser[p["sweep"], k + "__time"], ser[p["sweep"], k + "__drift_velocity"] / p["V0"]
        w = max(1, int(round(100.0 / max(tt[1] - tt[0], 1e-9))))         # running mean over 100 time units
        smooth = np.convolve(ud, np.ones(w) / w, mode="valid")
        stopped = p["flow_stopped_at"] is not None
        b.plot(tt[w - 1:], smooth, lw=1.0 if stopped else 0.6, color="C3" if stopped else "0.65",
               alpha=0.9, zorder=3 if stopped else 2)
    b.axhline(0.01, color="k", lw=0.6, ls=":")
    b.set(xlabel="t", ylabel="u_d / V0 (mean over 100 time units)",
          title="(5, 0.2), float32: each seed (red: stops flowing)")
    fig.savefig(path + ".part.png", dpi=110)
    os.replace(path + ".part.png", path)


def table(rows: list[dict]) -> str:
    lines = ["| (V0, a_y/a_x) | precision | runs | stopped | fraction (95 % CI) | stop times | tau (95 % CI) | "
             "flowing at t_end: Phi | u_d/V0 | x_c | y_c | Fisher p (f32 vs f64) |",
             "|---|---|---:|---:|---|---|---|---|---|---|---|---|"]

    def ms(d, f="{:.3f}"):
        return "–" if not d["n"] else (f.format(d["mean"]) + (f" ± {f.format(d['sem'])}" if d["n"] > 1 else ""))

    for r in rows:
        lo, hi = r["stopped_ci95"]
        lt = r["lifetime"]
        tau = "∞" if not lt["stops"] else f"{lt['tau']:.0f}"
        tau_hi = "∞" if not math.isfinite(lt["tau_high"]) else f"{lt['tau_high']:.0f}"
        fisher = f"{r['fisher_p_vs_float64']:.2f} " if "fisher_p_vs_float64" in r else ""
        lines.append(
            f"| ({r['V0']:g}, {r['friction_ratio']:g}) | {r['precision']} | {r['runs']} | {r['stopped']} | "
            f"{r['stopped_fraction']:.2f} ({lo:.2f}–{hi:.2f}) | {', '.join(f'{s:.0f}' for s in r['stop_times']) or '–'} | "
            f"{tau} ({lt['tau_low']:.0f}–{tau_hi}) | {ms(r['order_parameter'])} | {ms(r['drift_velocity'])} | "
            f"{ms(r['cyy_first_zero_x'], '{:.1f}')} | {ms(r['cyy_first_zero_y'], '{:.1f}')} | {fisher}|")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="?", default=DEFAULT)
    ap.add_argument("--figure", default=os.path.join(HERE, "arrest_t10000.png"))
    ap.add_argument("--summary", default=None, help="summary JSON (default RESULTS/summary.json)")
    args = ap.parse_args(argv)
    groups = load(args.results)
    rows = summarise(groups)
    summary = args.summary or os.path.join(args.results, "summary.json")
    with open(summary + ".part", "w") as fh:
        json.dump(rows, fh, indent=1)
    os.replace(summary + ".part", summary)
    if args.figure:
        figure(rows, groups, series(args.results), args.figure)
    print(table(rows))


if __name__ == "__main__":
    main()
