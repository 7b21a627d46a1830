"""Stalls and restarts of the flow in the stored t = 10^4 runs: is the arrest always for good?

    python media/reproduction/stalls.py [FOLDER ...] [--V0-min 3] [--json results/stalls.json]

FOLDER: stored sweep folders (``points.json`` and ``series.npz``, see stored.py) or sweep directories;
default: every stored L >= 80, t = 10^4 sweep (the diagram's seeds 0-3, the gas sweep, the arrest,
box-size and Fig. 2 a_x sweeps).  For each run with V0 >= --V0-min it takes the running mean of
u_d / V0 over the preceding 50 time units, as ``warplane.analysis.flow_stop_time`` does (the same
start-up of 50 time units left out), and finds the *stalls*: stretches where that mean is below
FLOW_MIN = 0.01 after the run has flowed.  A stall that ends before the record does is a *restart*
(the flow came back); the last stall, if it reaches the end, is the permanent stop, whose start is
the run's ``flow_stop_time``.  A trajectory stored twice (the arrest sweeps repeat seeds 0-3 of the
diagram and of the a_x sweep: same V0, a_y/a_x, a_x, L, starting seed and precision) counts once, from
the folder given first.  The series are read at their stored resolution (``series_every`` in
the output): a stall shorter than a few samples is not resolved.  The stored ``results/stalls.json``
was computed from the diagram's series at every t = 10, as stored up to commit 09223a4 (since thinned
to every 50: ``git show 09223a4:media/reproduction/results/diagram_t10000/series.npz``, the same for
``diagram_pp_t10000``, with the stored ``points.json`` beside it, gives those folders back).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[1]))
from stored import load_points  # noqa: E402
from warplane.analysis.phases import FLOW_MIN  # noqa: E402

RES = HERE / "results"
DEFAULT = [RES / "diagram_t10000", RES / "diagram_pp_t10000", RES / "diagram_gas_t10000",
           *sorted((RES / "arrest_t10000").glob("arrest_*")), *sorted(RES.glob("box_L*_t10000/box_*")),
           RES / "fig2_point_ax_t10000"]


def stalls(t, ud, V0: float, window: float = 50.0) -> list:
    """[(from, to)] of the stretches where the mean of u_d / V0 over the preceding ``window`` is below
    FLOW_MIN after the run first flowed; ``to`` is None for a stall that lasts to the end."""
    t = np.asarray(t, dtype=np.float64)
    c = np.concatenate([[0.0], np.cumsum(np.asarray(ud, dtype=np.float64) / float(V0))])
    start = np.searchsorted(t, t - window, side="right")
    idx = np.arange(t.size)
    smooth = (c[idx + 1] - c[start]) / (idx + 1 - start)
    ok = t - window >= t[0] + window                       # after the start-up, as flow_stop_time
    flowing = ok & (smooth >= FLOW_MIN)
    if not flowing.any():
        return []
    out, i, n = [], int(np.argmax(flowing)), t.size
    while i < n:
        if flowing[i]:
            i += 1
            continue
        j = i
        while j < n and not flowing[j]:
            j += 1
        out.append((float(t[i]), float(t[j]) if j < n else None))
        i = j
    return out


def analyse(folders, V0_min: float = 3.0) -> dict:
    runs, by_folder, seen = [], {}, set()
    for d in map(Path, folders):
        z = np.load(d / "series.npz")
        pts = [p for p in load_points(d) if p["V0"] >= V0_min]
        every, repeats = None, 0
        for p in pts:
            # the seed that started the run: per_point sweeps record it as derived_seed
            ident = (p["V0"], p["friction_ratio"], p["ax"], p["L"], p.get("derived_seed", p["seed"]),
                     p.get("precision"))
            if ident in seen:
                repeats += 1
                continue
            seen.add(ident)
            k = p["key"]
            t, ud = z[f"{k}__time"], z[f"{k}__drift_velocity"]
            every = float(t[1] - t[0])
            st = stalls(t, ud, p["V0"])
            restarts = [s for s in st if s[1] is not None]
            runs.append({"folder": d.name, "key": k, "V0": p["V0"], "friction_ratio": p["friction_ratio"],
                         "L": p["L"], "seed": p["seed"], "precision": p.get("precision", "float32"),
                         "stalls": st, "restarts": len(restarts),
                         "stopped_for_good_at": st[-1][0] if st and st[-1][1] is None else None,
                         "flow_stopped_at": p.get("flow_stopped_at")})
        by_folder[d.name] = {"runs": len(pts) - repeats, "repeats_left_out": repeats, "series_every": every}
    with_restart = [r for r in runs if r["restarts"]]
    return {"V0_min": V0_min, "flow_min": FLOW_MIN, "window": 50.0, "folders": by_folder, "runs": len(runs),
            "runs_with_a_restart": len(with_restart), "restarts": sum(r["restarts"] for r in runs),
            "restarted_then_stopped_for_good": sum(1 for r in with_restart if r["stopped_for_good_at"] is not None),
            "stopped_for_good": sum(1 for r in runs if r["stopped_for_good_at"] is not None),
            "run_list": runs}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*")
    ap.add_argument("--V0-min", type=float, default=3.0)
    ap.add_argument("--json", default=str(RES / "stalls.json"))
    a = ap.parse_args(argv)
    out = analyse(a.folders or DEFAULT, a.V0_min)
    for r in out["run_list"]:
        if r["restarts"]:
            st = ", ".join(f"{s[0]:g}-{'end' if s[1] is None else f'{s[1]:g}'}" for s in r["stalls"])
            print(f"{r['folder']}: ({r['V0']:g}, {r['friction_ratio']:g}) L = {r['L']:g} seed {r['seed']} "
                  f"{r['precision']}: stalls {st}")
    repeats = sum(f["repeats_left_out"] for f in out["folders"].values())
    print(f"{out['runs']} distinct runs with V0 >= {a.V0_min:g} ({repeats} repeats left out): "
          f"{out['stopped_for_good']} stop for good, "
          f"{out['runs_with_a_restart']} runs restart after a stall ({out['restarts']} restarts; "
          f"{out['restarted_then_stopped_for_good']} of these runs stop for good later)")
    if a.json:
        head = {k: v for k, v in out.items() if k != "run_list"}
        text = json.dumps(head, indent=1)[:-2] + ',\n "run_list": [\n' + ",\n".join(
            json.dumps(r) for r in out["run_list"]) + "\n ]\n}\n"
        Path(a.json).write_text(text)
        print(f"wrote {a.json}")
    return out


if __name__ == "__main__":
    main()
