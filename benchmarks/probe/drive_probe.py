"""The block path's step time against the drive: what a launch of 200 steps costs when its replicas
rebuild their lists often (fast drives) and when one replica is slower than the rest, and whether a
larger Verlet skin pays on the GPU (fewer rebuilds, longer rows).

    export PYTHONPATH=/tmp/site:$PWD        # on the GPU machine
    python3 benchmarks/probe/drive_probe.py [--device cuda:0] [--skins 0.4,0.6,0.8] [--out FILE.json]

Cases, 64 replicas of N = 6400 (L = 80) each, float32, the block path, from the lattice start
(init_steps = 0), --warm steps to flow, then the best of --repeats blocks of --steps steps:

* ``bench``: bench_engine.py's ensemble (V0 in [2, 6), a_x = 5, a_y/a_x = 0.5; a build every ~32 steps);
* ``v2``, ``v10``: every replica at V0 = 2 (no flow: almost no builds) or V0 = 10 (a build every ~20
  steps; diagram_cost_probe.py counts them on the CPU), a_x = 1, a_y/a_x = 0.5;
* ``v2+1v10``: 63 replicas at V0 = 2 and one at V0 = 10 (a launch ends with its slowest replica);
* ``diagram``: the 64 points of media/reproduction/sweeps/diagram_pp_t10000_seed3.toml (a_x = 1).

Each case at every skin, one Ensemble each from the same seeds; the rows are sorted and entries past
the cut-off add exact zeros, so every skin's positions must equal the first one's bit for bit
(checked, printed).  A table last.
"""
import argparse
import json
import time

import numpy as np
import warp as wp

import warplane as wl

DIAGRAM_V0 = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
DIAGRAM_RATIO = [0.0, 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 1.0]


def cases(L: float) -> dict:
    b = wl.Params(L=L, init_steps=0)
    return {
        "bench": [b.replace(V0=2.0 + 4.0 * r / 64, ax=5.0, friction_ratio=0.5) for r in range(64)],
        "v2": [b.replace(V0=2.0, friction_ratio=0.5)] * 64,
        "v10": [b.replace(V0=10.0, friction_ratio=0.5)] * 64,
        "v2+1v10": [b.replace(V0=2.0, friction_ratio=0.5)] * 63 + [b.replace(V0=10.0, friction_ratio=0.5)],
        "diagram": [b.replace(V0=v, friction_ratio=q) for v in DIAGRAM_V0 for q in DIAGRAM_RATIO],
    }


def timed(params, skin, a):
    e = wl.Ensemble(params, seeds=list(range(len(params))), device=a.device, precision="float32", skin=skin,
                    step_path=a.step_path)
    e.run(a.warm)
    wp.synchronize_device(a.device)
    walls = []
    for _ in range(a.repeats):
        t = time.perf_counter()
        e.run(a.steps)
        wp.synchronize_device(a.device)
        walls.append((time.perf_counter() - t) / a.steps)
    x = np.stack([s.positions for s in e.snapshots()])
    return min(walls), float(np.median(walls)), x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--skins", default="0.4,0.6,0.8")
    ap.add_argument("--cases", default="bench,v2,v10,v2+1v10,diagram")
    ap.add_argument("--L", type=float, default=80.0, help="box side (a dry run on the CPU: --L 10)")
    ap.add_argument("--warm", type=int, default=10000)
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--step-path", default="blocks")
    ap.add_argument("--out", default="")
    a = ap.parse_args(argv)
    wp.config.quiet = True
    skins = [float(s) for s in a.skins.split(",")]
    all_cases = cases(a.L)
    rows = []
    for name in a.cases.split(","):
        ref = None
        for skin in skins:
            best, med, x = timed(all_cases[name], skin, a)
            same = True if ref is None else bool(np.array_equal(x, ref))
            ref = x if ref is None else ref
            n = len(all_cases[name]) * x.shape[1]
            rows.append(dict(case=name, skin=skin, us_per_step=best * 1e6, median_us_per_step=med * 1e6,
                             particle_steps_per_s=n / best, same_bits_as_first_skin=same))
            print(f"{name:8s} skin {skin:.2f}  {best * 1e6:8.2f} us/step (median {med * 1e6:.2f})  "
                  f"{n / best:.3e} particle-steps/s  same bits: {same}", flush=True)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(dict(device=str(wp.get_device(a.device).name), date=time.strftime("%Y-%m-%d %H:%M UTC",
                      time.gmtime()), args=vars(a), rows=rows), f, indent=1)


if __name__ == "__main__":
    main()
