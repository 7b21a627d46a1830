"""The paper's Discussion conjecture, tested where two flowing states share a state point: does the
state that is realised dissipate less excess heat Q'_ex?

    python media/reproduction/excess_heat_by_state.py [RESULT_DIR ...] [--json OUT.json]

RESULT_DIR: sweep directories with many seeds of the same points; default: the arrest-statistics
sweeps ``results/arrest_t10000/*`` (the four figure points at L = 80, 16 float32 seeds and 2-4 float64
seeds each, t = 10^4).  For every state point and phase label (the classifier's) prints the runs,
and the mean and standard deviation over them of W'/N, Q'_hk/N and Q'_ex/N (its x and y parts) over
the window 5000 <= t <= 10^4 (eq. ene; from the stored energy balance or, in older point files, from
the stored T_x, T_y and u_d: ``warplane.analysis.stored_energy_balance``), and where a point has
runs of two flowing labels the difference of their mean Q'_ex/N with its standard error (Welch).
Runs labelled by the state they end in (``flow_stopped_at``: the part after the stop) still average
over the whole window, so jammed runs mix flow and arrest.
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
from warplane.analysis import stored_energy_balance  # noqa: E402
from stored import load_points  # noqa: E402

HERE = Path(__file__).resolve().parent
FLOWING = ("lane", "turbulence", "gas")
FIELDS = ("work_rate", "housekeeping_rate", "excess_rate", "excess_rate_x", "excess_rate_y")


def by_state(dirs) -> dict:
    """{"V0,ratio precision": {phase: {"runs": n, field: [mean, sd]}, "difference": {...}}}."""
    groups = collections.defaultdict(lambda: collections.defaultdict(list))
    for d in dirs:
        for r in load_points(d):
            key = f"({r['V0']:g}, {r['friction_ratio']:g}) {r.get('precision', '?')}"
            groups[key][r["phase"]].append(stored_energy_balance(r)[0])
    out = {}
    for key in sorted(groups):
        row = {}
        for ph, rs in sorted(groups[key].items()):
            row[ph] = {"runs": len(rs)}
            for f in FIELDS:
                v = np.array([x[f] for x in rs])
                row[ph][f] = [float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0]
        flowing = [ph for ph in FLOWING if ph in row and row[ph]["runs"] > 1]
        if len(flowing) == 2:
            a, b = (row[ph] for ph in flowing)
            se = math.sqrt(a["excess_rate"][1] ** 2 / a["runs"] + b["excess_rate"][1] ** 2 / b["runs"])
            diff = a["excess_rate"][0] - b["excess_rate"][0]
            row["difference"] = {"of": f"{flowing[0]} - {flowing[1]}", "excess_rate": diff, "error": se,
                                 "sigmas": diff / se if se > 0 else None}
        out[key] = row
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="*")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    dirs = [Path(d) for d in a.dirs] or sorted(p for p in (HERE / "results" / "arrest_t10000").iterdir() if p.is_dir())
    res = by_state(dirs)
    print("| point, precision | phase | runs | W'/N | Q'_hk/N | Q'_ex/N | Q'_ex,x/N | Q'_ex,y/N |")
    print("|---|---|---|---|---|---|---|---|")
    for key, row in res.items():
        for ph, st in row.items():
            if ph == "difference":
                continue
            cells = " | ".join(f"{st[f][0]:.3f} ± {st[f][1]:.3f}" for f in FIELDS)
            print(f"| {key} | {ph} | {st['runs']} | {cells} |")
    for key, row in res.items():
        if "difference" in row:
            d = row["difference"]
            print(f"{key}: Q'_ex/N of {d['of']} = {d['excess_rate']:.3f} ± {d['error']:.3f} ({d['sigmas']:.1f} sigma)")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
