"""Does a commit keep the CPU trajectory?  Record one run's states at a few steps, then compare two records.

    git worktree add --detach /tmp/wt COMMIT
    python benchmarks/probe/trajectory_probe.py record /tmp/wt OUT_A.npz [--steps 0,100,500,1000,1500,3000]
    python benchmarks/probe/trajectory_probe.py compare OUT_A.npz OUT_B.npz

``record`` imports warplane from the given checkout (checked) and runs the L = 40 lanes example of
media/make_media.py (V0 = 4, a_y/a_x = 1, seed 1, CPU); step 0 is the state after the initial protocol.
``compare`` prints, per recorded step, the largest position difference (minimum image) and velocity
difference, and Phi of both.  Round-off (a changed order or form of a float operation) shows as a
difference that starts at one ulp and grows smoothly, by ~e^(7..11 t) in these runs; a change of
physics as a jump.  Used with ``git bisect run`` to find 1d749b1 (docs/performance.md, 2026-12-17).
"""

import argparse
import os
import sys

import numpy as np


def record(checkout, out, steps):
    sys.path.insert(0, os.path.abspath(checkout))
    import warplane as wl
    if not os.path.realpath(wl.__file__).startswith(os.path.realpath(checkout)):
        sys.exit(f"warplane was imported from {wl.__file__}, not from {checkout}")
    sim = wl.Simulation(wl.Params(L=40.0, V0=4.0, friction_ratio=1.0), device="cpu", seed=1)
    data = {"L": 40.0, "steps": np.array(steps)}
    for s in steps:
        if s > sim.step:
            sim.run(s - sim.step)
        snap = sim.snapshot()
        data[f"x{s}"], data[f"v{s}"], data[f"phi{s}"] = snap.positions, snap.velocities, sim.order_parameter()
        print(f"step {sim.step}: Phi = {data[f'phi{s}']:.6f}", flush=True)
    np.savez(out, **data)


def compare(a_path, b_path):
    a, b = np.load(a_path), np.load(b_path)
    L = float(a["L"])
    print(f"{'step':>6} {'max|dx|':>10} {'max|dv|':>10} {'Phi A':>9} {'Phi B':>9}")
    for s in a["steps"]:
        if f"x{s}" not in b:
            continue
        dx = a[f"x{s}"] - b[f"x{s}"]
        dx -= L * np.round(dx / L)
        dv = a[f"v{s}"] - b[f"v{s}"]
        print(f"{s:>6} {np.abs(dx).max():>10.2e} {np.abs(dv).max():>10.2e} "
              f"{float(a[f'phi{s}']):>9.5f} {float(b[f'phi{s}']):>9.5f}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("checkout")
    r.add_argument("out")
    r.add_argument("--steps", default="0,100,500,1000,1500,3000")
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args(argv)
    if args.cmd == "record":
        steps = sorted({int(s) for s in args.steps.split(",")})
        if steps[0] < 0:
            ap.error("--steps must be integers >= 0")
        record(args.checkout, args.out, steps)
    else:
        compare(args.a, args.b)


if __name__ == "__main__":
    main()
