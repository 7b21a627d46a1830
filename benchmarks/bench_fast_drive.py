"""A fast drive on the CUDA graph path: steps/s of an ensemble at large V0, and its unsafe blocks.

At V0 = 20 (a_x = 1, a_y/a_x = 1, the gas-like corner of the paper's diagram) the fastest particles
move 0.025-0.028 sigma a step.  A captured graph block tests the list every CHECK_EVERY steps and
flags a step longer than its bound (``warplane.steppers.graphs``); a flagged ("unsafe") block is redone.  This
benchmark times a batch as the production sweeps run it (``replicas`` systems of L^2 particles,
V0 spread over ``--V0`` values, the paper's initial protocol, then ``--warm`` steps untimed) and
reports the step time, particle-steps/s, the unsafe blocks of the timed steps, and the fastest
particle's step length at the end.  It uses only the public API, so that the same script times an
older tree in the same run (``PYTHONPATH=OLD python benchmarks/bench_fast_drive.py ...``):

    python benchmarks/bench_fast_drive.py --device cuda:0 --V0 20 --replicas 8 --warm 20000 --steps 20000
    python benchmarks/bench_fast_drive.py --device cpu --L 20 --replicas 2 --warm 200 --steps 400   # smoke

Prints one JSON line (``--out FILE`` writes it too).
"""

import argparse
import json
import time

import numpy as np
import warp as wp

import warplane as wl


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--V0", default="20", help="comma-separated V0 values, cycled over the replicas")
    ap.add_argument("--friction-ratio", type=float, default=1.0)
    ap.add_argument("--replicas", type=int, default=8)
    ap.add_argument("--warm", type=int, default=20000, help="untimed steps after the initial protocol")
    ap.add_argument("--steps", type=int, default=20000, help="timed steps")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--label", default="", help="a name for the tree timed (printed with the result)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    v0s = [float(v) for v in a.V0.split(",")]
    base = wl.Params(L=a.L, V0=v0s[0], ax=1.0, friction_ratio=a.friction_ratio)
    params = [base.replace(V0=v0s[i % len(v0s)]) for i in range(a.replicas)]
    t0 = time.perf_counter()
    if a.replicas == 1:
        sim = wl.Simulation(params[0], seed=0, device=a.device, precision=a.precision)
    else:
        sim = wl.Ensemble(params, seeds=list(range(a.replicas)), device=a.device, precision=a.precision)
    sim.run(a.warm)
    wp.synchronize_device(a.device)
    t_warm = time.perf_counter() - t0
    before = sim.unsafe_blocks
    t1 = time.perf_counter()
    sim.run(a.steps)
    wp.synchronize_device(a.device)
    dt = time.perf_counter() - t1
    snaps = [sim.snapshot()] if a.replicas == 1 else sim.snapshots()   # one device-to-host copy
    fastest = max(float(np.hypot(*s.velocities.T).max()) for s in snaps) * base.dt
    n = base.N
    res = dict(label=a.label, device=a.device, L=a.L, V0=v0s, friction_ratio=a.friction_ratio,
               replicas=a.replicas, precision=a.precision, warm_steps=a.warm, steps=a.steps,
               warm_seconds=round(t_warm, 3), seconds=round(dt, 4), us_per_step=round(1e6 * dt / a.steps, 3),
               particle_steps_per_s=float(f"{a.replicas * n * a.steps / dt:.4g}"),
               unsafe_blocks_timed=sim.unsafe_blocks - before, unsafe_blocks_warm=before,
               fastest_step_sigma=round(fastest, 5), warplane=getattr(wl, "__file__", ""))
    line = json.dumps(res)
    print(line)
    if a.out:
        with open(a.out, "a") as f:
            f.write(line + "\n")
    return res


if __name__ == "__main__":
    main()
