"""The CPU list build alone (``NeighborList.launch_build``: one launch of
``kernels.build_cells_serial`` plus the cell-count clear and the rebuild-flag clear) at N = 6400.

    python benchmarks/probe/build_probe.py [--reps 100] [--blocks 5]

The state is the bench state of ``cpu_profile.py`` (its ``bench_params``: L = 80, float64) after 1000
steps from seed 0, so two trees built from the same seed time the same positions.  Prints process
CPU time per build (best and median over the blocks, ``cpu_profile.timed``; robust to other load on
a shared machine) and the list's totals (entries, and the j < i entries: ``first``), which two trees
must share.  To compare trees, run it in each with ``PYTHONPATH`` set to the tree, alternated.
"""
import argparse

from cpu_profile import bench_params, timed  # this folder is on sys.path when run as a script

import warplane as wl
from warplane import _warp


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=100)
    ap.add_argument("--blocks", type=int, default=5)
    a = ap.parse_args()
    _warp.init()
    e = wl.Simulation(bench_params(), seed=0).run(1000).engine
    nl = e._nlist
    x = e._x[e._parity]
    _, _, cpu_best, cpu_median = timed(lambda: nl.launch_build(x, e._rebuild, e._status), a.reps, a.blocks)
    print(f"build us: min {cpu_best * 1e6:.0f} median {cpu_median * 1e6:.0f}; entries {int(nl.count.numpy().sum())}, "
          f"j < i entries {int(nl.first.numpy().sum())}")


if __name__ == "__main__":
    main()
