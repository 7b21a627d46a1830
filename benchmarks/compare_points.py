"""Compare a sweep's point files with stored ones: the same phases and numbers after a change of the code
that must not change the physics (a kernel's speed-up, a new step path), to round-off.

Every ``*.json`` point file of NEW is matched by name with STORED's; their numbers (every numeric leaf,
lists included) are compared exactly and by relative difference, their strings (the phase) for
equality.  Left out: the wall times and the fields that describe how a run was done, not what it
found (``--skip``), and small numbers that are zero in round-off in both (``--zero``: an arrested
state's order-parameter spread).  A run that moved one bit of its trajectory differs at O(1) after
10^7 chaotic steps, so "max relative difference ~1e-10" means the same trajectories, with the
host's float64 reductions done in another order.

    python benchmarks/compare_points.py NEW/points media/reproduction/results/diagram_pp_t10000/points \
        --out compare_with_stored.json --what "..."

Exit status 1 if a phase differs, a point is missing, or a number differs by more than ``--tol``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

SKIP = ("batch_wall_seconds", "wall_seconds", "unsafe_blocks", "step_path", "device", "device_name", "created", "host")


def leaves(obj, path=""):
    """(path, value) of every number and string of a JSON value."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from leaves(v, f"{path}.{k}" if path else k)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from leaves(v, f"{path}[{i}]")
    elif isinstance(obj, bool) or obj is None or isinstance(obj, str):
        yield path, obj
    elif isinstance(obj, (int, float)):
        yield path, float(obj)


def compare(new: dict, old: dict, skip=SKIP, zero: float = 1e-15) -> dict:
    """Counts and the largest relative difference of two point records."""
    a = {p: v for p, v in leaves(new) if p.split(".")[0].split("[")[0] not in skip}
    b = {p: v for p, v in leaves(old) if p.split(".")[0].split("[")[0] not in skip}
    out = {"numbers": 0, "exactly_equal": 0, "max_rel_diff": 0.0, "worst": None, "differs": [],
           "only_new": sorted(set(a) - set(b)), "only_stored": sorted(set(b) - set(a))}
    for p in sorted(set(a) & set(b)):
        x, y = a[p], b[p]
        if not (isinstance(x, float) and isinstance(y, float)):
            if x != y:
                out["differs"].append(p)
            continue
        out["numbers"] += 1
        if x == y or (math.isnan(x) and math.isnan(y)):
            out["exactly_equal"] += 1
            continue
        if abs(x) < zero and abs(y) < zero:
            continue
        rel = abs(x - y) / max(abs(x), abs(y))
        if rel > out["max_rel_diff"]:
            out["max_rel_diff"], out["worst"] = rel, p
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("new", help="folder of the new run's point files")
    ap.add_argument("stored", help="folder of the stored point files")
    ap.add_argument("--out", help="write the comparison here (JSON)")
    ap.add_argument("--what", default="", help="a line saying what was compared (kept in the JSON)")
    ap.add_argument("--tol", type=float, default=1e-8, help="largest relative difference accepted")
    ap.add_argument("--zero", type=float, default=1e-15, help="numbers below this in both are round-off zeros")
    ap.add_argument("--skip", default=",".join(SKIP), help="top-level fields left out")
    a = ap.parse_args(argv)
    skip = tuple(s for s in a.skip.split(",") if s)
    names = sorted(f for f in os.listdir(a.new) if f.endswith(".json"))
    if not names:
        print(f"no point files in {a.new}", file=sys.stderr)
        return 1
    rows, missing = [], []
    for f in names:
        path = os.path.join(a.stored, f)
        if not os.path.exists(path):
            missing.append(f)
            continue
        with open(os.path.join(a.new, f)) as fh:
            new = json.load(fh)
        with open(path) as fh:
            old = json.load(fh)
        r = compare(new, old, skip, a.zero)
        r.update(key=f[:-5], phase_new=new.get("phase"), phase_stored=old.get("phase"))
        rows.append(r)
    summary = {
        "what": a.what, "points": len(rows), "missing_in_stored": missing,
        "same_phase": sum(r["phase_new"] == r["phase_stored"] for r in rows),
        "numbers_compared": sum(r["numbers"] for r in rows),
        "exactly_equal": sum(r["exactly_equal"] for r in rows),
        "max_rel_diff": max((r["max_rel_diff"] for r in rows), default=0.0),
        "fields_differing": sorted({p for r in rows for p in r["differs"]}),
        "skipped": list(skip), "zero_below": a.zero, "rows": rows,
    }
    if a.out:
        tmp = a.out + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(summary, fh, indent=1)
        os.replace(tmp, a.out)
    print(f"{summary['points']} points, {summary['same_phase']} with the same phase, "
          f"{summary['numbers_compared']} numbers, {summary['exactly_equal']} exactly equal, "
          f"max relative difference {summary['max_rel_diff']:.3g}; missing in stored: {len(missing)}; "
          f"fields differing: {summary['fields_differing'] or 'none'}")
    bad = missing or summary["same_phase"] < len(rows) or summary["max_rel_diff"] > a.tol \
        or summary["fields_differing"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
