"""Whether two warplane trees step the same bits on a device: one system on the graph path and 8
replicas on the block path (float32 and float64), from the lattice start, ``--steps`` steps; the
positions and velocities are saved, and ``--compare`` checks another tree's file against them.

    PYTHONPATH=/tmp/site:TREE_A python3 benchmarks/probe/bits_ab.py --save A.npz
    PYTHONPATH=/tmp/site:TREE_B python3 benchmarks/probe/bits_ab.py --save B.npz --compare A.npz
"""
import argparse
import sys

import numpy as np
import warp as wp

import warplane as wl


def states(device: str, steps: int) -> dict:
    out = {}
    base = wl.Params(L=40.0, V0=6.0, friction_ratio=0.5, init_steps=0)
    for prec in ("float32", "float64"):
        s = wl.Simulation(base, device=device, seed=1, precision=prec, step_path="graph")
        s.run(steps)
        snap = s.snapshot()
        out[f"graph_{prec}_x"], out[f"graph_{prec}_v"] = snap.positions, snap.velocities
        e = wl.Ensemble([base.replace(V0=2.0 + r) for r in range(8)], seeds=list(range(8)), device=device,
                        precision=prec, step_path="blocks")
        e.run(steps)
        out[f"blocks_{prec}_x"] = np.stack([q.positions for q in e.snapshots()])
        out[f"blocks_{prec}_v"] = np.stack([q.velocities for q in e.snapshots()])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--save", required=True)
    ap.add_argument("--compare", default="")
    a = ap.parse_args(argv)
    wp.config.quiet = True
    out = states(a.device, a.steps)
    np.savez(a.save, **out)
    print(f"{wl.__file__}: {a.steps} steps on {a.device} saved to {a.save}")
    if a.compare:
        ref = np.load(a.compare)
        bad = [k for k in out if not np.array_equal(out[k], ref[k])]
        for k in out:
            d = np.abs(out[k] - ref[k]).max()
            print(f"  {k:20s} {'same bits' if k not in bad else f'DIFFERENT, max |diff| {d:.3e}'}")
        print("bits: all the same" if not bad else f"bits: {len(bad)} of {len(out)} arrays differ")
        sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
