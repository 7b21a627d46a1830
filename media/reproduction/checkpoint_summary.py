"""What a sweep's batch checkpoint holds so far: the window averages and psi of a batch cut before its end.

    python media/reproduction/checkpoint_summary.py CHECKPOINT [--json OUT.json]

CHECKPOINT: a batch checkpoint of ``warplane sweep`` (``DIR/checkpoints/<first key>+<points>.npz``).  For
each point of the batch, from the series and the accumulators stored in it: the time reached; Phi, u_d / V0,
T_x and T_y (``analysis.phase_features``, as the point files) over average_from <= t <= the time reached (the sweep's window, cut short); the
first-shell demixing psi of the frames taken so far (``analysis.SpeciesDemixing``: its frames' values, their
mean and the standard error of the mean over frames) and C_yy's first zeros where frames were taken.  The
same numbers a finished point file would hold over a shorter window; nothing is run.
"""

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from warplane import Params  # noqa: E402
from warplane.analysis import SpeciesDemixing, VelocityCorrelation, phase_features  # noqa: E402
from warplane.io.checkpoint import read_checkpoint  # noqa: E402


def summary(path) -> dict:
    state, extra = read_checkpoint(path)
    settings = extra["sweep_batch"]
    arrays = extra["arrays"]
    t = np.asarray(arrays["series__time"], dtype=np.float64)[:, 0]
    window = t >= settings["average_from"] - 1e-9
    n = int(state["params"][0]["density"] * state["params"][0]["L"] ** 2)
    runs = []
    for i, key in enumerate(settings["keys"]):
        p = state["params"][i]

        def col(name):
            a = np.asarray(arrays[f"series__{name}"], dtype=np.float64)
            return a[:, i if a.shape[1] > 1 else 0]

        rec = {"key": key, "V0": p["V0"], "friction_ratio": p["friction_ratio"], "L": p["L"], "N": n,
               "run_seed": int(state["seeds"][i]), "t_reached": float(t[-1]),
               "window": [float(settings["average_from"]), float(t[-1])], "samples": int(window.sum())}
        if window.any():
            series = {k: col(k) for k in ("drift_velocity", "order_parameter", "order_parameter_y",
                                          "kinetic_energy_x", "kinetic_energy_y")}
            series["time"] = t
            f = phase_features(series, Params.from_dict(p), t_min=float(settings["average_from"]))  # as the point files
            rec.update(order_parameter=f.phi, drift_over_V0=f.flow, temperature_x=f.temperature_x,
                       temperature_y=f.temperature_y)
        st = {k.split("__", 1)[1]: v for k, v in arrays.items() if k.startswith(f"dmx{i}__")}
        if st:
            d = SpeciesDemixing.from_state_dict(st)
            vals = np.asarray(d.frame_values, dtype=np.float64)
            rec["psi_frames"] = [float(v) for v in vals]
            if vals.size:
                rec["psi"] = d.as_fields()["species_demixing"]
                rec["psi_frame_mean"] = float(vals.mean())
                rec["psi_sem_over_frames"] = float(vals.std(ddof=1) / math.sqrt(vals.size)) if vals.size > 1 else None
        st = {k.split("__", 1)[1]: v for k, v in arrays.items() if k.startswith(f"corr{i}__")}
        if st:
            c = VelocityCorrelation.from_state_dict(st)
            try:
                rec["cyy_first_zero_x"], rec["cyy_first_zero_y"] = float(c.first_zero_x), float(c.first_zero_y)
            except ValueError:
                pass
        runs.append(rec)
    return {"checkpoint": Path(path).name, "settings": settings, "runs": runs}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    out = summary(a.checkpoint)
    for r in out["runs"]:
        psi = r.get("psi")
        print(f"({r['V0']:g}, {r['friction_ratio']:g}) L = {r['L']:g} run seed {r['run_seed']}: to t = {r['t_reached']:g}, "
              f"Phi {r.get('order_parameter', math.nan):.3f}, u_d/V0 {r.get('drift_over_V0', math.nan):.3f}, "
              f"T_y {r.get('temperature_y', math.nan):.2f}, psi {psi if psi is None else round(psi, 4)} "
              f"({len(r.get('psi_frames', []))} frames)")
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {a.json}")
    return out


if __name__ == "__main__":
    main()
