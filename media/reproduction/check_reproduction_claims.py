"""Check the numbers of docs/reproduction.md that a close reading questioned, from the stored results.

    python media/reproduction/check_reproduction_claims.py [--results media/reproduction/results]

Loads the stored results and prints, claim by claim, the numbers the text should say.  CPU, seconds.
"""

import argparse
import collections
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from warplane.analysis import flow_stop_time  # noqa: E402
from warplane.analysis.phases import FLOW_MIN  # noqa: E402
from stored import load_points  # noqa: E402

HERE = Path(__file__).resolve().parent


def old_gas_labels(res: Path) -> dict:
    """The t = 2000 diagram (run_paper_points.py): its stored labels and what they rest on."""
    rows = json.loads((res / "phase_diagram_ax1_t2000.json").read_text())
    count = collections.Counter(r["phase"] for r in rows)
    gas = [r for r in rows if r["phase"] == "gas"]
    print(f"[t = 2000 diagram] {len(rows)} points, labels {dict(count)}")
    print(f"  'gas' points: {[(r['V0'], r['friction_ratio']) for r in gas]}")
    print(f"  their Phi {min(r['phi'] for r in gas):.3f}-{max(r['phi'] for r in gas):.3f}, std Phi "
          f"{min(r['phi_std'] for r in gas):.3f}-{max(r['phi_std'] for r in gas):.3f}, u_d/V0 "
          f"{min(r['ud_over_V0'] for r in gas):.3f}-{max(r['ud_over_V0'] for r in gas):.3f}")
    moved = [(r["V0"], r["friction_ratio"], r["phase"], r["ud_over_V0"]) for r in rows
             if (r["phase"] in ("no-flow", "jammed")) == (r["ud_over_V0"] >= FLOW_MIN)]
    print(f"  labels whose flow / no-flow side changes with today's FLOW_MIN = {FLOW_MIN}: {moved}")
    stored = sorted(set(rows[0]) | set(np.load(res / "phase_diagram_ax1_t2000.npz").files))
    print(f"  stored fields: {stored}: no T_x, T_y and no C_yy per point, so the current classifier's "
          "disordered-flow branch cannot be re-applied (no relabel)")
    return {"n": len(rows), "gas": len(gas)}


def interface_peaks(res: Path) -> list:
    """Fig. 3 (V0 = 4, a_y/a_x = 1): T_A's peak at each of the two interfaces, per seed."""
    z = np.load(res / "long_analysis_t10000.npz")
    pts = np.load(res / "long_points_t10000.npz")
    out = []
    for i in np.flatnonzero((pts["V0"] == 4.0) & (pts["friction_ratio"] == 1.0)):
        t = z["temperature"][i]
        n = len(t)
        k1 = int(np.argmax(t))
        dist = np.abs(((np.arange(n) - k1 + n // 2) % n) - n // 2)
        k2 = int(np.argmax(np.where(dist > n // 4, t, -np.inf)))
        out.append((int(pts["seed"][i]), float(t[k1]), float(t[k2]), float(np.median(t))))
        print(f"[Fig. 3] seed {pts['seed'][i]}: interface peaks T_A = {t[k1]:.3f} (y = {z['y'][k1]:.1f}) and "
              f"{t[k2]:.3f} (y = {z['y'][k2]:.1f}); median {np.median(t):.3f}")
    return out


def spike_bursts(res: Path, threshold: float = 0.3) -> dict:
    """Fig. 5 (V0 = 5, a_y/a_x = 0.5): when Phi(t) drops below ``threshold``; the long quiet stretches."""
    pts = np.load(res / "long_points_t10000.npz")
    t = pts["time"]
    out = {}
    for i in np.flatnonzero((pts["V0"] == 5.0) & (pts["friction_ratio"] == 0.5)):
        low = t[pts["order_parameter"][:, i] < threshold]
        low = low[low > 100.0]                       # after the start-up (Phi starts at the mixed value)
        gaps = [(a, b) for a, b in zip(low[:-1], low[1:]) if b - a >= 1000.0]
        out[int(pts["seed"][i])] = {"last_drop": float(low[-1]), "quiet": gaps}
        print(f"[Fig. 5] seed {pts['seed'][i]}: {low.size} samples with Phi < {threshold} after t = 100; "
              f"quiet (no drop) for >= 1000 over {[(float(a), float(b)) for a, b in gaps]}; last drop at "
              f"t = {low[-1]:.0f} (run ends at {t[-1]:.0f})")
    return out


def yc_over_L(res: Path) -> dict:
    """C_yy(0, y)'s first zero y_c / L of the disordered flows at L = 80 (t = 10^4 diagram) and L = 40."""
    rows = load_points(res / "diagram_t10000")
    by_ratio = collections.defaultdict(list)
    for r in rows:
        if r["phase"] in ("turbulence", "gas") and r["order_parameter"] < 0.55 and r["cyy_first_zero_y"]:
            by_ratio[r["friction_ratio"]].append(r["cyy_first_zero_y"] / r["L"])
    for ratio, v in sorted(by_ratio.items()):
        print(f"[y_c] L = 80, a_y/a_x = {ratio}: y_c / L = {min(v):.3f}-{max(v):.3f} ({len(v)} runs)")
    for name in ("fig6_point", "gas_probe"):
        for r in load_points(res / "cpu_L40" / name):
            if r.get("cyy_first_zero_y"):
                print(f"[y_c] L = 40 ({name}) ({r['V0']}, {r['friction_ratio']}) seed {r['seed']}: "
                      f"y_c / L = {r['cyy_first_zero_y'] / r['L']:.3f}, x_c / L = {r['cyy_first_zero_x'] / r['L']:.3f}")
    return {k: (min(v), max(v)) for k, v in by_ratio.items()}


def lane_phi(res: Path) -> dict:
    """Phi at a_y/a_x = 1 against V0 in the t = 10^4 diagram (two seeds)."""
    rows = load_points(res / "diagram_t10000")
    out = {}
    for V0 in sorted({r["V0"] for r in rows}):
        v = [r["order_parameter"] for r in rows if r["V0"] == V0 and r["friction_ratio"] == 1.0]
        out[V0] = v
        print(f"[Phi, a_y/a_x = 1] V0 = {V0:g}: Phi = {', '.join(f'{x:.4f}' for x in v)} (mean {np.mean(v):.4f})")
    flat = [x for V0 in (3.0, 4.0, 5.0, 6.0) for x in out[V0]]
    print(f"  V0 = 3-6: all runs within {max(flat) - min(flat):.4f}, seed means within "
          f"{max(np.mean(out[V]) for V in (3.0, 4.0, 5.0, 6.0)) - min(np.mean(out[V]) for V in (3.0, 4.0, 5.0, 6.0)):.4f}")
    return out


def fig6_L40(res: Path) -> dict:
    """The L = 40 Fig. 6 point (CPU): did a seed stop flowing inside the 500 <= t <= 1000 window?"""
    d = res / "cpu_L40" / "fig6_point"
    z = np.load(d / "series.npz")
    out = {}
    for r in load_points(d):
        k = r["key"]
        stop = flow_stop_time(z[f"{k}__time"], z[f"{k}__drift_velocity"], r["V0"])
        out[r["seed"]] = (r["flow_stopped_at"], stop)
        print(f"[Fig. 6, L = 40] seed {r['seed']}: stored flow_stopped_at = {r['flow_stopped_at']}, from the "
              f"thinned series {stop:.0f}; window from {r['average_from']:g}; phase {r['phase']}; "
              f"x_c = {r['cyy_first_zero_x']:.1f}, y_c = {r['cyy_first_zero_y']:.1f}")
    return out


def xc_scaling(res: Path) -> dict:
    """C_yy's first zero x_c against L (box_size_t10000.json): a straight line x_c = a + b L through the
    three boxes' means, and the exponent of x_c ~ L^alpha (least squares in log-log)."""
    rows = json.loads((res / "box_size_t10000.json").read_text())["rows"]
    out = {}
    for pt in sorted({(r["V0"], r["friction_ratio"]) for r in rows}):
        rs = sorted((r for r in rows if (r["V0"], r["friction_ratio"]) == pt), key=lambda r: r["L"])
        L = np.array([r["L"] for r in rs])
        xc = np.array([r["cyy_first_zero_x"]["mean"] for r in rs])
        b, a = np.polyfit(L, xc, 1)
        alpha = np.polyfit(np.log(L), np.log(xc), 1)[0]
        out[pt] = (a, b, alpha)
        print(f"[x_c(L)] ({pt[0]:g}, {pt[1]:g}): x_c / L = {', '.join(f'{x / b_:.3f}' for x, b_ in zip(xc, L))} at "
              f"L = {', '.join(f'{b_:g}' for b_ in L)}; x_c = {a:.2f} + {b:.4f} L; x_c ~ L^{alpha:.2f}")
    return out


def precision_independent(res: Path) -> dict:
    """float64 seeds 0-3 start from the initial conditions of float32 seeds 0-3: the stop fractions
    compared on independent samples (float32 seeds 4-15 against float64 seeds 0-3)."""
    sys.path.insert(0, str(HERE))
    import arrest_statistics as ars

    groups = ars.load(str(res / "arrest_t10000"))
    out = {}
    for (V0, fr) in sorted({(k[0], k[1]) for k in groups}):
        f32 = [p for p in groups[(V0, fr, "float32")] if p["seed"] >= 4]
        f64 = groups[(V0, fr, "float64")]
        k32 = sum(p["flow_stopped_at"] is not None for p in f32)
        k64 = sum(p["flow_stopped_at"] is not None for p in f64)
        p = ars.fisher_exact(k32, len(f32) - k32, k64, len(f64) - k64)
        shared = sorted({p["seed"] for p in f64})
        out[(V0, fr)] = (k32, len(f32), k64, len(f64), p)
        print(f"[float32 vs float64] ({V0:g}, {fr:g}): float32 seeds 4-15 stop {k32}/{len(f32)}, float64 seeds "
              f"{shared[0]}-{shared[-1]} {k64}/{len(f64)}, Fisher p = {p:.2f}")
    return out


def stall_summary(res: Path) -> dict:
    """Stalls and restarts of the flow (stalls.json, written by stalls.py)."""
    d = json.loads((res / "stalls.json").read_text())
    print(f"[stalls] {d['runs']} distinct runs with V0 >= {d['V0_min']:g}: {d['stopped_for_good']} stop for good; "
          f"{d['runs_with_a_restart']} runs flow again after a stall ({d['restarts']} restarts), "
          f"{d['restarted_then_stopped_for_good']} of them stop for good later")
    for r in d["run_list"]:
        if r["restarts"] and r["stopped_for_good_at"] is not None:
            st = ", ".join(f"{a:g}-{'end' if b is None else f'{b:g}'}" for a, b in r["stalls"])
            print(f"  {r['folder']} ({r['V0']:g}, {r['friction_ratio']:g}) L = {r['L']:g} seed {r['seed']} "
                  f"{r['precision']}: 50-unit mean of u_d/V0 < 0.01 over {st}")
    return d


def lane_column(res: Path) -> dict:
    """Phi at a_y/a_x = 1 from V0 = 4 to 20 (the diagram's seeds 0-1 and the gas sweep, t = 10^4)."""
    rows = load_points(res / "diagram_t10000") + load_points(res / "diagram_gas_t10000")
    out = {}
    for V0 in sorted({r["V0"] for r in rows}):
        v = [r["order_parameter"] for r in rows if r["V0"] == V0 and r["friction_ratio"] == 1.0]
        out[V0] = float(np.mean(v))
    print("[Phi, a_y/a_x = 1, V0 = 1-20] " + ", ".join(f"{V0:g}: {m:.3f}" for V0, m in out.items()))
    return out


def onset_late_flow(res: Path) -> dict:
    """At a_x = 1, V0 = 2.25 (the a_x scan, t = 2000): how fast the seeds that flow by t = 2000 drift
    early (250 <= t <= 500, the thinned series) and over the window 1000-2000 (the point files); and the
    t = 500 coarse scan's onset (stage_a.npz)."""
    d = res / "onset_ax_t2000"
    z = np.load(d / "series.npz")
    out = {}
    for r in load_points(d):
        if r["ax"] == 1.0 and r["V0"] == 2.25 and r["phase"] not in ("no-flow", "jammed"):
            t, u = z[f"{r['key']}__time"], z[f"{r['key']}__drift_velocity"] / r["V0"]
            early = float(u[(t >= 250) & (t <= 500)].mean())
            out[r["seed"]] = (early, r["drift_velocity"] / r["V0"])
    print(f"[onset, a_x = 1, V0 = 2.25] flowing seeds {sorted(out)}: u_d/V0 over 250-500 "
          f"{min(v[0] for v in out.values()):.3f}-{max(v[0] for v in out.values()):.3f}, over 1000-2000 "
          f"{min(v[1] for v in out.values()):.3f}-{max(v[1] for v in out.values()):.3f}")
    a = np.load(res / "stage_a.npz")
    print("[onset, t = 500 coarse scan] " + ", ".join(f"a_x = {x:g}: V0 = {o:g}" for x, o in zip(a["ax"], a["onset"])))
    return out


def precision_averages(res: Path) -> dict:
    """float64 against float32: the averages over the seeds that flow to t = 10^4 (arrest summary.json),
    their difference in combined standard errors."""
    rows = json.loads((res / "arrest_t10000" / "summary.json").read_text())
    by = {(r["V0"], r["friction_ratio"], r["precision"]): r for r in rows}
    out = {}
    for (V0, fr) in sorted({(r["V0"], r["friction_ratio"]) for r in rows}):
        a, b = by[(V0, fr, "float32")], by[(V0, fr, "float64")]
        for k in ("order_parameter", "drift_velocity"):
            x, y = a[k], b[k]
            z = (y["mean"] - x["mean"]) / math.hypot(x["sem"], y["sem"])
            out[(V0, fr, k)] = z
            name = "u_d/V0" if k == "drift_velocity" else "Phi"           # summary.json stores u_d / V0
            print(f"[float64 - float32 averages] ({V0:g}, {fr:g}) {name}: {x['mean']:.3f} +- {x['sem']:.3f} "
                  f"({x['n']} runs) against {y['mean']:.3f} +- {y['sem']:.3f} ({y['n']}): z = {z:.1f}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=str(HERE / "results"))
    res = Path(ap.parse_args(argv).results)
    old_gas_labels(res)
    interface_peaks(res)
    spike_bursts(res)
    yc_over_L(res)
    lane_phi(res)
    fig6_L40(res)
    xc_scaling(res)
    precision_independent(res)
    stall_summary(res)
    lane_column(res)
    onset_late_flow(res)
    precision_averages(res)


if __name__ == "__main__":
    main()
