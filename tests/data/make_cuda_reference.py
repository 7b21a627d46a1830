"""Writes cpu_float64_reference.npz, the CPU float64 trajectory that tests/test_cuda.py compares the
CUDA float64 path with (the GPU machines have no CPU kernel compiler, so the CPU run is stored).

    python tests/data/make_cuda_reference.py

The file holds the start state (a snapshot after the paper's initial protocol), the parameters, the
state after STEPS steps on the CPU in float64, and two measures of how far rounding alone moves this
trajectory in STEPS steps (from which the CUDA test derives its tolerance):

* ``order_dx``, ``order_dv``: the full-row force kernel that CUDA uses, run on the CPU, against the
  CPU's half-row kernel (a change of summation order; 0 here: both add a particle's pair forces in
  increasing neighbour order);
* ``kick_dx``, ``kick_dv``: the end-state change caused by displacing every start position by
  KICK = 1e-15 sigma (about one rounding unit of a coordinate of order 1-10): the amplification of
  a rounding-sized error over the run.  CUDA's fused multiply-adds change results by about one
  rounding unit per operation and step.
"""

import json
from pathlib import Path

import numpy as np
import warp

import warplane as wl

STEPS = 400
KICK = 1e-15
HERE = Path(__file__).parent


def main() -> None:
    p = wl.Params(L=20.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=300)
    start = wl.Simulation(p, seed=1).snapshot()
    end = wl.Simulation.from_snapshot(p, start).run(STEPS).snapshot()
    full = wl.Simulation.from_snapshot(p, start)
    full._serial_step = False          # the full-row kernel of the CUDA path, on the CPU
    full_end = full.run(STEPS).snapshot()
    d = full_end.positions - end.positions
    d -= p.L * np.round(d / p.L)
    kicked = wl.Snapshot(start.positions + KICK * np.random.default_rng(0).normal(size=start.positions.shape),
                         start.velocities, start.species, start.L)
    kick_end = wl.Simulation.from_snapshot(p, kicked).run(STEPS).snapshot()
    dk = kick_end.positions - end.positions
    dk -= p.L * np.round(dk / p.L)
    np.savez_compressed(
        HERE / "cpu_float64_reference.npz",
        params=json.dumps(p.to_dict()), steps=STEPS,
        positions0=start.positions, velocities0=start.velocities, species=start.species,
        positions=end.positions, velocities=end.velocities, images=end.images,
        order_dx=np.abs(d).max(), order_dv=np.abs(full_end.velocities - end.velocities).max(),
        kick=KICK, kick_dx=np.abs(dk).max(), kick_dv=np.abs(kick_end.velocities - end.velocities).max(),
        warp_version=warp.config.version,
    )
    print(f"after {STEPS} steps: summation order |dx| {np.abs(d).max():.3g}, "
          f"|dv| {np.abs(full_end.velocities - end.velocities).max():.3g}; a {KICK:g} kick: "
          f"|dx| {np.abs(dk).max():.3g}, |dv| {np.abs(kick_end.velocities - end.velocities).max():.3g}")


if __name__ == "__main__":
    main()
