"""A/B of spatial sorting on one system: run STEPS steps with a given sort_every, optionally from a
randomly permuted particle order, and print the time per step (wall and process CPU time).

    python benchmarks/probe/sort_ab.py --sort-every 200 --shuffle --steps 6000
    python benchmarks/probe/sort_ab.py --sort-every 0 --shuffle --steps 6000     # the same-run baseline

Run the two alternately (A B A B ...) on a shared machine and compare medians.
"""
import argparse
import os
import time

import numpy as np

import warplane as wl
from warplane import _warp


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--sort-every", type=int, default=0)
    ap.add_argument("--shuffle", action="store_true")
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    _warp.init()
    p = wl.Params(L=args.L, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    sim = wl.Simulation(p, seed=0, device=args.device)
    snap = sim.snapshot()
    if args.shuffle:
        q = np.random.default_rng(0).permutation(snap.N)
        snap = wl.Snapshot(snap.positions[q], snap.velocities[q], snap.species[q], snap.L, snap.time, snap.step,
                           snap.images[q])
    sim = wl.Simulation.from_snapshot(p, snap, device=args.device, sort_every=args.sort_every)
    sim.run(200)
    sim.thermo()
    t, c = time.perf_counter(), time.process_time()
    sim.run(args.steps)
    sim.thermo()
    wall, cpu = (time.perf_counter() - t) / args.steps, (time.process_time() - c) / args.steps
    print(f"N={sim.N} sort_every={args.sort_every} shuffle={args.shuffle} steps={args.steps}: "
          f"wall {wall * 1e6:.1f} us/step, process CPU {cpu * 1e6:.1f} us/step, list builds "
          f"{sim.neighbor_list_builds}, sorts {sim.engine._order.sorts}, load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
