"""The Verlet skin on the CPU: step time at N = 6400 for several skins, and the check that the
trajectory does not depend on it (rows sorted, entries past the cut-off add exact zeros).

    taskset -c 1 python benchmarks/probe/skin_probe.py [--skins 0.4,0.3,0.25,0.2,0.5] [--rounds 4]
        [--V0 4] [--ratio 0.5] [--steps 1000]

One Simulation per skin from the same seed (by default V0 = 4, a_x = 5, a_y/a_x = 0.5; float64,
1000 steps to flow), then rounds of --steps steps each, the skins alternated (forward, then reversed), process
CPU time per step.  Prints whether every skin's positions equal the first one's bit for bit.
"""
import argparse
import time

import numpy as np
import warp as wp

import warplane as wl


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skins", default="0.4,0.3,0.25,0.2,0.5")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--V0", type=float, default=4.0)
    ap.add_argument("--ax", type=float, default=5.0)
    ap.add_argument("--ratio", type=float, default=0.5, help="a_y/a_x")
    ap.add_argument("--steps", type=int, default=1000, help="steps a round")
    a = ap.parse_args(argv)
    wp.config.quiet = True
    base = wl.Params(L=80.0, V0=a.V0, ax=a.ax, friction_ratio=a.ratio)
    skins = [float(s) for s in a.skins.split(",")]
    sims = {s: wl.Simulation(base, seed=0, precision="float64", skin=s) for s in skins}
    for sim in sims.values():
        sim.run(1000)
    res = {s: [] for s in skins}
    builds = {s: 0 for s in skins}
    for rnd in range(a.rounds):
        for s in (skins if rnd % 2 == 0 else skins[::-1]):
            c = time.process_time()
            b = sims[s].neighbor_list_builds
            sims[s].run(a.steps)
            res[s].append((time.process_time() - c) / a.steps * 1e6)
            builds[s] += sims[s].neighbor_list_builds - b
    ref = sims[skins[0]].snapshot().positions
    for s in skins:
        same = np.array_equal(sims[s].snapshot().positions, ref)
        print(f"skin {s}: us/step median {np.median(res[s]):.0f} best {min(res[s]):.0f} "
              f"(a build every {a.rounds * a.steps / max(builds[s], 1):.1f} steps) "
              f"{np.round(res[s]).astype(int).tolist()}; positions equal to skin {skins[0]}'s: {same}")


if __name__ == "__main__":
    main()
