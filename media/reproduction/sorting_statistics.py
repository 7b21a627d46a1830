"""Sorted against unsorted runs, statistically: Phi and u_d over seeds (a correctness check of the spatial sort).

    python media/reproduction/sorting_statistics.py [--seeds 8] [--workers 1] [--V0 4] [--out DIR]

A spatial sort changes the order of each force sum, so a sorted run leaves the unsorted trajectory
by round-off and, the dynamics being chaotic, soon follows another one. What must agree is the
statistics. Two CPU sweeps of the same state points, float64, one with ``sort_every = 200`` and one
without, ``--seeds`` seeds each (each point its own initial condition, seed_mode = "per_point", the
same in both sweeps): per point and quantity, the seeds' window averages, their means with standard
errors, Welch's t, and the exact two-sided permutation p-value of the difference of the means (all
C(2n, n) splits of the pooled values: no assumption on the distribution, which is bimodal where some
runs jam); and the fraction of runs still flowing at the end (u_d/V0 >= 0.01 over the window) with
Fisher's exact test. Agreement: every p >= 0.01 (four comparisons and two fractions per sweep).
"""

import argparse
import json
import math
import os
import sys
import tempfile

import itertools

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", ".."))
from warplane.sweep import SweepConfig, load_results, run_sweep  # noqa: E402

sys.path.insert(0, HERE)
import arrest_statistics as ars  # noqa: E402

POINTS = {"V0": [4.0], "friction_ratio": [0.2, 1.0]}


def config(seeds: int, sort_every: int, workers: int, V0: float = 4.0) -> SweepConfig:
    run = {"t_end": 300.0, "average_from": 100.0, "thermo_every": 1000, "precision": "float64",
           "workers": workers, "name": f"sorting_{sort_every}"}
    if sort_every:
        run["sort_every"] = sort_every
    return SweepConfig.from_dict({"params": {"L": 20.0}, "sweep": {**POINTS, "V0": [V0], "n_seeds": seeds,
                                                                    "seed_mode": "per_point"}, "run": run},
                                 name=run["name"])


def welch(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    se = math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    return float((a.mean() - b.mean()) / se) if se > 0 else float("nan")


def permutation_p(a, b) -> float:
    """Exact two-sided permutation p-value of mean(a) - mean(b): the share of the C(n_a + n_b, n_a)
    splits of the pooled values whose difference of means is at least as large in magnitude."""
    pooled = np.concatenate([np.asarray(a, float), np.asarray(b, float)])
    na, total = len(a), pooled.sum()
    obs = abs(np.mean(a) - np.mean(b))
    n, hits, count = len(pooled), 0, 0
    for idx in itertools.combinations(range(n), na):
        sa = pooled[list(idx)].sum()
        d = abs(sa / na - (total - sa) / (n - na))
        hits += d >= obs - 1e-12 * max(1.0, obs)
        count += 1
    return hits / count


def fisher_p(a: int, na: int, b: int, nb: int) -> float:
    """Two-sided Fisher exact test of equal fractions a/na and b/nb (arrest_statistics.fisher_exact)."""
    return ars.fisher_exact(a, na - a, b, nb - b)


def compare(plain: list[dict], sorted_: list[dict]) -> list[dict]:
    rows = []
    for V0 in sorted({r["V0"] for r in plain}):
        for fr in POINTS["friction_ratio"]:
            sel = lambda rs: [r for r in rs if r["V0"] == V0 and r["friction_ratio"] == fr]   # noqa: E731
            a, b = sel(plain), sel(sorted_)
            assert [r["seed"] for r in a] == [r["seed"] for r in b]
            row = {"V0": V0, "friction_ratio": fr, "seeds": len(a)}
            fa = sum(r["drift_velocity"] / V0 >= 0.01 for r in a)
            fb = sum(r["drift_velocity"] / V0 >= 0.01 for r in b)
            row["flowing"] = {"unsorted": int(fa), "sorted": int(fb), "fisher_p": fisher_p(fb, len(b), fa, len(a))}
            for key, scale in (("order_parameter", 1.0), ("drift_velocity", 1.0 / V0)):
                x, y = [r[key] * scale for r in a], [r[key] * scale for r in b]
                row[key] = {"unsorted_mean": float(np.mean(x)), "unsorted_sem": float(np.std(x, ddof=1) / math.sqrt(len(x))),
                            "sorted_mean": float(np.mean(y)), "sorted_sem": float(np.std(y, ddof=1) / math.sqrt(len(y))),
                            "welch_t": welch(y, x), "permutation_p": permutation_p(y, x),
                            "identical_runs": int(sum(u == v for u, v in zip(x, y))),
                            "unsorted": [float(v) for v in x], "sorted": [float(v) for v in y]}
            rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--V0", type=float, default=4.0)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "sorting_statistics"))
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as work:
        res = {}
        for k in (0, 200):
            d = os.path.join(work, f"sort{k}")
            run_sweep(config(a.seeds, k, a.workers, a.V0), d, progress=False)
            res[k] = load_results(d)
    rows = compare(res[0], res[200])
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "sorting_statistics.json")
    with open(path + ".part", "w") as fh:
        json.dump({"sort_every": 200, "L": 20.0, "V0": a.V0, "t_end": 300.0, "average_from": 100.0, "rows": rows}, fh, indent=1)
    os.replace(path + ".part", path)
    print("| (V0, a_y/a_x) | seeds | flowing unsorted / sorted (Fisher p) | Φ unsorted | Φ sorted | t, perm. p | "
          "u_d/V0 unsorted | u_d/V0 sorted | t, perm. p |")
    print("|---|---:|---|---|---|---|---|---|---|")
    for r in rows:
        o, u, f = r["order_parameter"], r["drift_velocity"], r["flowing"]
        print(f"| ({r['V0']:g}, {r['friction_ratio']:g}) | {r['seeds']} | {f['unsorted']} / {f['sorted']} ({f['fisher_p']:.2f}) | "
              f"{o['unsorted_mean']:.4f} ± {o['unsorted_sem']:.4f} | {o['sorted_mean']:.4f} ± {o['sorted_sem']:.4f} | "
              f"{o['welch_t']:+.2f}, {o['permutation_p']:.3f} | {u['unsorted_mean']:.4f} ± {u['unsorted_sem']:.4f} | "
              f"{u['sorted_mean']:.4f} ± {u['sorted_sem']:.4f} | {u['welch_t']:+.2f}, {u['permutation_p']:.3f} |")


if __name__ == "__main__":
    main()
