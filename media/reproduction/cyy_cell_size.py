"""C_yy's first zeros against the coarse-graining cell at fixed L = 80 (docs/reproduction.md, "Correlation lengths and box size").

    python media/reproduction/cyy_cell_size.py [--out media/reproduction/results/cyy_cell_size/cyy_cell_size.json]

The box-size runs measure x_c, y_c with 2σ cells at L = 80, 120, 160 and find x_c ≈ 0.2 L. Here the
same frames are coarse-grained with cells of 1, 2 and 4σ: the stored snapshots of the t = 10^4 runs
(``results/long_points_t10000.npz``: (4, 0) and (5, 0.2), 3 seeds each, frames at t = 2000 and 10^4),
one C_yy per run and cell size over the frames at which the run still flows (u_d/V0 ≥ 0.01 over
the 50 time units before the frame). A zero that is a length of the box or of the flow moves little
with the cell; one set by the cell would scale with it.
"""

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", ".."))
import warplane as wl  # noqa: E402
from warplane.analysis import VelocityCorrelation  # noqa: E402

CELLS = (1.0, 2.0, 4.0)
POINTS = ((4.0, 0.0), (5.0, 0.2))
FRAMES = (2000.0, 10000.0)


def flowing_at(d, r: int, t: float) -> bool:
    time, ud = d["time"], d["drift_velocity"][:, r] / d["V0"][r]
    m = (time > t - 50.0) & (time <= t + 1e-9)
    return bool(np.mean(ud[m]) >= 0.01)


def measure(path: str) -> list[dict]:
    d = np.load(path)
    L = float(d["L"])
    rows = []
    for r in range(len(d["V0"])):
        point = (float(d["V0"][r]), float(d["friction_ratio"][r]))
        if point not in POINTS:
            continue
        frames = [k for k, t in enumerate(d["snapshot_time"]) if float(t) in FRAMES and flowing_at(d, r, float(t))]
        row = {"V0": point[0], "friction_ratio": point[1], "seed": int(d["seed"][r]), "L": L,
               "frames_t": [float(d["snapshot_time"][k]) for k in frames]}
        for cell in CELLS:
            c = VelocityCorrelation(cell_size=cell)
            for k in frames:
                c.accumulate(wl.Snapshot(d["positions"][k, r].astype(np.float64), d["velocities"][k, r].astype(np.float64),
                                         d["species"][r], L, float(d["snapshot_time"][k])))
            xc, yc = (c.first_zero_x, c.first_zero_y) if frames else (float("nan"), float("nan"))
            row[f"x_c_cell{cell:g}"] = None if np.isnan(xc) else float(xc)
            row[f"y_c_cell{cell:g}"] = None if np.isnan(yc) else float(yc)
        rows.append(row)
    return rows


def table(rows) -> str:
    head = "| (V0, a_y/a_x) | seed | frames (t) | " + " | ".join(f"x_c, {c:g}σ cells" for c in CELLS) + " | " + \
           " | ".join(f"y_c, {c:g}σ" for c in CELLS) + " |"
    out = [head, "|" + "---|" * (3 + 2 * len(CELLS))]
    f = lambda v: "–" if v is None else f"{v:.1f}"   # noqa: E731
    for r in rows:
        out.append(f"| ({r['V0']:g}, {r['friction_ratio']:g}) | {r['seed']} | {', '.join(f'{t:g}' for t in r['frames_t']) or '–'} | "
                   + " | ".join(f(r[f'x_c_cell{c:g}']) for c in CELLS) + " | "
                   + " | ".join(f(r[f'y_c_cell{c:g}']) for c in CELLS) + " |")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.path.join(HERE, "results", "long_points_t10000.npz"))
    ap.add_argument("--out", default=os.path.join(HERE, "results", "cyy_cell_size", "cyy_cell_size.json"))
    a = ap.parse_args(argv)
    rows = measure(a.data)
    with open(a.out + ".part", "w") as fh:
        json.dump(rows, fh, indent=1)
    os.replace(a.out + ".part", a.out)
    print(table(rows))


if __name__ == "__main__":
    main()
