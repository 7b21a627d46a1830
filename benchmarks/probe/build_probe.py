"""The CPU list build alone (``NeighborList.launch_build``: one launch of
``kernels.build_cells_serial`` plus the cell-count clear and the rebuild-flag clear) at N = 6400.

    python benchmarks/probe/build_probe.py [--reps 100] [--blocks 5]

The state is the bench state of ``cpu_profile.py`` (L = 80, V0 = 4, a_x = 5, a_y/a_x = 0.5, float64)
after 1000 steps from seed 0, so two trees built from the same seed time the same positions.  Prints
process CPU time per build (min and median over the blocks; robust to other load on a shared
machine) and the list's totals (entries, and the j < i entries: ``first``), which two trees must
share.  To compare trees, run it in each with ``PYTHONPATH`` set to the tree, alternated.
"""
import argparse
import time

import numpy as np

import warplane as wl
from warplane import _warp


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=100)
    ap.add_argument("--blocks", type=int, default=5)
    a = ap.parse_args()
    _warp.init()
    p = wl.Params(L=80.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    sim = wl.Simulation(p, seed=0).run(1000)
    e = sim.engine
    nl = e._nlist
    x = e._x[e._parity]
    res = []
    for _ in range(a.blocks):
        t = time.process_time()
        for _ in range(a.reps):
            nl.launch_build(x, e._rebuild, e._status)
        res.append((time.process_time() - t) / a.reps * 1e6)
    print(f"build us: min {min(res):.0f} median {float(np.median(res)):.0f}; entries {int(nl.count.numpy().sum())}, "
          f"j < i entries {int(nl.first.numpy().sum())}")


if __name__ == "__main__":
    main()
