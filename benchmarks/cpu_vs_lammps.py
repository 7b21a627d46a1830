"""warplane against LAMMPS (serial) on the CPU, interleaved block by block in one process.

    python benchmarks/cpu_vs_lammps.py [--L 80] [--block 200] [--rounds 10] [--precision float64]
        [--builder cells] [--out DIR]

The same model and state point as ``bench_engine.py --lammps`` (V0 = 4, a_x = 5, a_y/a_x = 0.5,
WCA, dt = 0.001, skin 0.4; LAMMPS through ``fix addforce`` with atom-style variables,
``benchmarks/lammps_baseline.py``).  After both are set up and warmed up, blocks of ``--block``
steps alternate: warplane, LAMMPS, warplane, LAMMPS, ... ``--rounds`` times, so that both see the
same state of a shared machine; each round gives a ratio warplane / LAMMPS of its two blocks.
Reported: the median and range of the per-round ratios, and the ratio of the best blocks.  Skipped
with a note where LAMMPS is not installed (``pip install "lammps[mpi]"``).
"""

import argparse
import datetime
import json
import os
import platform
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, os.path.dirname(__file__))
import warplane as wl  # noqa: E402
from warplane import _warp  # noqa: E402

import lammps_baseline  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, default=80)
    ap.add_argument("--block", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--precision", default="float64")
    ap.add_argument("--builder", default=None, help="warplane neighbour builder (default: the engine's)")
    ap.add_argument("--sort-every", type=int, default=0,
                    help="warplane's sort_every (0 = off, the default; LAMMPS sorts its atoms every 1000 steps)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    ok, note = lammps_baseline.available()
    if not ok:
        print(note)
        return
    _warp.init()
    base = wl.Params(L=float(a.L), V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    sim = wl.Simulation(base, device="cpu", seed=0, precision=a.precision, neighbor_builder=a.builder,
                        sort_every=a.sort_every)
    sim.run(200)  # warm-up, as the LAMMPS system's 200 steps
    lmp = lammps_baseline.LammpsSystem(a.L)
    wl_t, lmp_t = [], []
    try:
        for _ in range(a.rounds):
            t = time.perf_counter()
            sim.run(a.block)
            wl_t.append((time.perf_counter() - t) / a.block)
            lmp_t.append(lmp.run_block(a.block))
    finally:
        lmp.close()
    wl_t, lmp_t = np.array(wl_t), np.array(lmp_t)
    ratio = wl_t / lmp_t
    res = dict(date=datetime.date.today().isoformat(), cpu=platform.processor() or platform.machine(),
               N=a.L ** 2, block=a.block, rounds=a.rounds, precision=sim.precision,
               builder=sim.engine._nlist.builder, sort_every=a.sort_every, lammps=note, warp=wp.__version__,
               warplane_us=(wl_t * 1e6).round(1).tolist(), lammps_us=(lmp_t * 1e6).round(1).tolist(),
               ratio_median=float(np.median(ratio)), ratio_min=float(ratio.min()), ratio_max=float(ratio.max()),
               ratio_best_blocks=float(wl_t.min() / lmp_t.min()), load_average=os.getloadavg()[0])
    line = (f"N = {a.L ** 2}, {a.rounds} rounds of {a.block} steps ({sim.precision}, builder {res['builder']}, "
            f"sort_every {a.sort_every}): "
            f"warplane median {np.median(wl_t) * 1e6:.0f} us/step (best {wl_t.min() * 1e6:.0f}), LAMMPS "
            f"median {np.median(lmp_t) * 1e6:.0f} (best {lmp_t.min() * 1e6:.0f}); warplane / LAMMPS per round: "
            f"median {res['ratio_median']:.2f} [{res['ratio_min']:.2f}-{res['ratio_max']:.2f}], best blocks "
            f"{res['ratio_best_blocks']:.2f}; load average {res['load_average']:.2f}")
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        stamp = datetime.datetime.now().strftime("%Y-%m-%d_%H%M")
        with open(os.path.join(a.out, f"{stamp}_cpu_vs_lammps_{res['builder']}_{sim.precision}_sort{a.sort_every}.json"), "w") as fh:
            json.dump(res, fh, indent=1)
    print(line)


if __name__ == "__main__":
    main()
