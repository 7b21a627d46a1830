"""The neighbour rows' memory layout on the CPU: each particle's row contiguous (the transposed view
of :func:`warplane.neighbors.new_rows`) against the GPUs' layout (the k-th entries of all particles
contiguous), step time at N = 6400, and the check that the trajectories are the same bit for bit.

    taskset -c 1 python benchmarks/probe/rows_probe.py [--rounds 8] [--steps 1000] [--V0 4] [--ratio 0.5]
        [--precision float64]

Two Simulations from the same seed (by default the bench state V0 = 4, a_x = 5, a_y/a_x = 0.5, L = 80),
1000 steps to flow, then rounds of --steps steps, the layouts alternated (forward, then reversed),
process CPU time per step; prints the median and the per-round ratio by-particle / by-k.
"""
import argparse
import time

import numpy as np
import warp as wp

import warplane as wl
import warplane.neighbors as nb


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--steps", type=int, default=1000, help="steps a round")
    ap.add_argument("--V0", type=float, default=4.0)
    ap.add_argument("--ax", type=float, default=5.0)
    ap.add_argument("--ratio", type=float, default=0.5, help="a_y/a_x")
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--precision", default="float64")
    a = ap.parse_args(argv)
    wp.config.quiet = True
    base = wl.Params(L=a.L, V0=a.V0, ax=a.ax, friction_ratio=a.ratio)
    sims = {}
    for name, flag in (("by_particle", True), ("by_k", False)):
        nb.ROWS_BY_PARTICLE_ON_CPU = flag
        sims[name] = wl.Simulation(base, seed=0, precision=a.precision)
        sims[name].run(1000)
    nb.ROWS_BY_PARTICLE_ON_CPU = True
    names = list(sims)
    res = {n: [] for n in names}
    for rnd in range(a.rounds):
        for n in (names if rnd % 2 == 0 else names[::-1]):
            c = time.process_time()
            sims[n].run(a.steps)
            res[n].append((time.process_time() - c) / a.steps * 1e6)
    same = np.array_equal(sims["by_particle"].snapshot().positions, sims["by_k"].snapshot().positions)
    ratio = np.array(res["by_particle"]) / np.array(res["by_k"])
    for n in names:
        print(f"{n}: us/step median {np.median(res[n]):.0f} best {min(res[n]):.0f} {np.round(res[n]).astype(int).tolist()}")
    print(f"by_particle / by_k per round: median {np.median(ratio):.3f} [{ratio.min():.3f}-{ratio.max():.3f}]; "
          f"positions equal bit for bit: {same}")


if __name__ == "__main__":
    main()
