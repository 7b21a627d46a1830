"""What a phase-diagram batch does beyond the bench step, measured on the CPU: how often each state
point rebuilds its Verlet list, and what the sweep's recorders cost on the host.

    taskset -c 0 python benchmarks/probe/diagram_cost_probe.py [--L 40] [--steps 100000] [--out FILE.json]

1. List builds: one Simulation a state (the bench state of bench_engine.py, V0 = 4, a_x = 5,
   a_y/a_x = 0.5, and states of the L = 80 diagram, a_x = 1), run --steps steps to flow, then builds
   counted over --steps more (the CPU counts every build; the list test and trigger are the GPU's).
   The interval is a property of the trajectory, not of the device.
2. Recorders: the host time of one frame of each analysis the sweep accumulates (VelocityCorrelation
   and TransverseCoherence every correlation_every steps, SpeciesDemixing every demixing_every) on an
   N = 6400 snapshot, and of the snapshot itself (here a host copy; on a GPU a device-to-host copy),
   scaled to a 64-point t = 10^4 batch of media/reproduction/sweeps/diagram_pp_t10000_seed3.toml
   (251 C_yy/kappa frames and 26 psi frames a point over 5000 <= t <= 10^4).
"""
import argparse
import json
import time

import warp as wp

import warplane as wl
from warplane.analysis import SpeciesDemixing, TransverseCoherence, VelocityCorrelation

STATES = [(4.0, 5.0, 0.5), (2.0, 1.0, 0.5), (4.0, 1.0, 0.5), (6.0, 1.0, 0.5), (8.0, 1.0, 0.5),
          (10.0, 1.0, 0.5), (10.0, 1.0, 0.0), (10.0, 1.0, 1.0)]


def per_call(f, n: int) -> float:
    f()
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=float, default=40.0, help="box side of the list-build runs")
    ap.add_argument("--steps", type=int, default=100_000, help="steps to flow, then steps counted")
    ap.add_argument("--out", default="", help="write the results as JSON here")
    a = ap.parse_args(argv)
    wp.config.quiet = True
    builds = []
    for V0, ax, ratio in STATES:
        sim = wl.Simulation(wl.Params(L=a.L, V0=V0, ax=ax, friction_ratio=ratio), device="cpu", seed=3)
        sim.run(a.steps)
        b0 = sim.neighbor_list_builds
        sim.run(a.steps)
        nb = sim.neighbor_list_builds - b0
        row = dict(V0=V0, ax=ax, friction_ratio=ratio, L=a.L, steps=a.steps, builds=nb,
                   steps_per_build=a.steps / nb if nb else None, order_parameter=sim.thermo()["order_parameter"])
        builds.append(row)
        every = f"one every {a.steps / nb:7.1f} steps" if nb else "none"
        print(f"V0 {V0:5.1f}  a_x {ax:3.1f}  a_y/a_x {ratio:3.1f}: {nb:6d} builds in {a.steps} steps, {every};"
              f" Phi {row['order_parameter']:.2f}", flush=True)

    sim = wl.Simulation(wl.Params(L=80.0, V0=5.0, friction_ratio=0.5), device="cpu", seed=1)
    sim.run(2000)
    snap = sim.snapshot()
    c, k, d = VelocityCorrelation(cell_size=2.0), TransverseCoherence(cell_size=2.0), SpeciesDemixing()
    ms = dict(cyy=per_call(lambda: c.accumulate(snap), 20) * 1e3, kappa=per_call(lambda: k.accumulate(snap), 20) * 1e3,
              psi=per_call(lambda: d.accumulate(snap), 5) * 1e3, snapshot=per_call(sim.snapshot, 20) * 1e3)
    batch_s = 64 * (251 * (ms["cyy"] + ms["kappa"]) + 26 * ms["psi"]) / 1e3
    print(f"one N = 6400 frame: C_yy {ms['cyy']:.2f} ms, kappa {ms['kappa']:.2f} ms, psi {ms['psi']:.2f} ms, "
          f"snapshot {ms['snapshot']:.2f} ms; a 64-point t = 10^4 batch: {batch_s:.1f} s of host analysis")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(dict(list_builds=builds, recorder_ms=ms, diagram_batch_analysis_s=batch_s), fh, indent=1)


if __name__ == "__main__":
    main()
