"""How alike the seeds of the stored L = 80, t = 10^4 diagram are (docs/reproduction.md, "The phase diagram (Fig. 4)").

    python media/reproduction/seed_agreement.py [RESULT_DIR ...] [--json OUT.json]

RESULT_DIR: packed sweeps; default ``results/diagram_t10000`` (seeds 0, 1: one initial condition per
seed for all 64 points) and ``results/diagram_pp_t10000`` (seeds 2, 3: each point its own initial
condition). Per seed: the count of each phase label (``warplane.sweep.point_phase``) and the jammed
points with their ``flow_stopped_at``. Per pair of seeds: the number of the 64 points at which both
carry the same label, and the two-sided Fisher exact test of that count against seeds 0 and 1's (the
only pair that shares its initial conditions point by point): does an independent initial condition per
point make two diagrams less alike? Also the Fisher test of each other seed's jam count, and of the
other seeds' jams together, against seeds 0 and 1's together, and the number of points at which every
seed gives the same label. Prints a table last; writes the JSON (default ``results/seed_agreement.json``).
"""

import argparse
import collections
import itertools
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from arrest_statistics import fisher_exact  # noqa: E402
from warplane.io import atomic_write  # noqa: E402
from warplane.sweep import point_phase  # noqa: E402
from stored import load_points  # noqa: E402

HERE = Path(__file__).resolve().parent
DEFAULT_DIRS = [HERE / "results" / "diagram_t10000", HERE / "results" / "diagram_pp_t10000"]
#: The pair whose runs share one initial condition for all points (seed_mode "shared"): the reference.
REFERENCE_PAIR = (0, 1)


def labels_by_seed(dirs) -> dict:
    """{seed: {(V0, a_y/a_x): (label, flow_stopped_at)}} over the point files of ``dirs``."""
    out = collections.defaultdict(dict)
    for d in dirs:
        for r in load_points(d):
            point = (float(r["V0"]), float(r["friction_ratio"]))
            if point in out[int(r["seed"])]:
                raise ValueError(f"seed {r['seed']} has two runs at {point} ({d})")
            out[int(r["seed"])][point] = (point_phase(r), r.get("flow_stopped_at"))
    return dict(sorted(out.items()))


def summarise(by_seed: dict) -> dict:
    seeds = list(by_seed)
    points = sorted(set.intersection(*(set(v) for v in by_seed.values())))
    per_seed = {}
    for s in seeds:
        labs = [by_seed[s][p][0] for p in points]
        per_seed[s] = {"labels": dict(collections.Counter(labs)),
                       "jammed": [{"V0": p[0], "friction_ratio": p[1], "flow_stopped_at": by_seed[s][p][1]}
                                  for p in points if by_seed[s][p][0] == "jammed"]}
    n = len(points)
    pairs = {}
    for a, b in itertools.combinations(seeds, 2):
        same = sum(by_seed[a][p][0] == by_seed[b][p][0] for p in points)
        pairs[f"{a}-{b}"] = {"same": same, "points": n,
                             "differ_at": [list(p) for p in points if by_seed[a][p][0] != by_seed[b][p][0]]}
    ref_key = "%d-%d" % REFERENCE_PAIR
    ref = pairs.get(ref_key)
    if ref is not None:
        for key, v in pairs.items():
            if key != ref_key:
                v["fisher_p_vs_reference"] = fisher_exact(v["same"], n - v["same"], ref["same"], n - ref["same"])
    ref_seeds = [r for r in REFERENCE_PAIR if r in per_seed]
    ref_jams = sum(len(per_seed[r]["jammed"]) for r in ref_seeds)
    others = [s for s in seeds if s not in ref_seeds]
    for s in others:
        k = len(per_seed[s]["jammed"])
        per_seed[s]["fisher_p_jams_vs_reference"] = fisher_exact(k, n - k, ref_jams, n * len(ref_seeds) - ref_jams)
    summary = {"points": n, "reference_pair": list(REFERENCE_PAIR), "seeds": per_seed, "pairs": pairs,
               "all_seeds_agree": sum(len({by_seed[s][p][0] for s in seeds}) == 1 for p in points)}
    if others and ref_seeds:
        k = sum(len(per_seed[s]["jammed"]) for s in others)
        summary["jams_others_vs_reference"] = {
            "others": others, "jammed": k, "runs": n * len(others), "reference_jammed": ref_jams,
            "reference_runs": n * len(ref_seeds),
            "fisher_p": fisher_exact(k, n * len(others) - k, ref_jams, n * len(ref_seeds) - ref_jams)}
    return summary


def table(summary: dict) -> str:
    lines = ["| pair | same label | Fisher p against seeds 0-1 |", "|---|---:|---:|"]
    for key, v in summary["pairs"].items():
        p = v.get("fisher_p_vs_reference")
        lines.append(f"| {key} | {v['same']}/{v['points']} | {'-' if p is None else f'{p:.2f}'} |")
    lines += ["", "| seed | labels | jammed (V0, a_y/a_x, t_stop) | jams: Fisher p against seeds 0-1 |",
              "|---|---|---|---:|"]
    for s, v in summary["seeds"].items():
        labs = ", ".join(f"{k} {c}" for k, c in sorted(v["labels"].items()))
        jams = "; ".join(f"({j['V0']:g}, {j['friction_ratio']:g}, {j['flow_stopped_at']})" for j in v["jammed"])
        p = v.get("fisher_p_jams_vs_reference")
        lines.append(f"| {s} | {labs} | {jams} | {'-' if p is None else f'{p:.2f}'} |")
    lines.append(f"\nall seeds give the same label at {summary['all_seeds_agree']} of {summary['points']} points")
    j = summary.get("jams_others_vs_reference")
    if j:
        lines.append(f"jams of seeds {j['others']}: {j['jammed']}/{j['runs']} against {j['reference_jammed']}/"
                     f"{j['reference_runs']} (Fisher p = {j['fisher_p']:.2f})")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="*", default=[str(d) for d in DEFAULT_DIRS])
    ap.add_argument("--json", default=str(HERE / "results" / "seed_agreement.json"))
    a = ap.parse_args(argv)
    summary = summarise(labels_by_seed(a.dirs))
    if a.json:
        with atomic_write(a.json, "w") as fh:
            json.dump(summary, fh, indent=1)
    print(table(summary))
    return summary


if __name__ == "__main__":
    main()
