"""Where a CPU step goes at N = 6400 (L = 80, skin 0.4): launch overhead, the step kernel alone,
the list build, the host loop's own checks, the spatial sort, and the step kernel in a shuffled
particle order against the same state sorted along the Hilbert curve.

    python benchmarks/probe/cpu_profile.py [--L 80] [--reps 200]

Times are per call, best and median of a few blocks (the machine may be shared: see the load
average printed at the end).
"""
import argparse
import os
import time

import numpy as np
import warp as wp

import warplane as wl
from warplane import _warp


@wp.kernel
def empty(a: wp.array(dtype=float)):
    pass


def timed(fn, reps, blocks=5):
    """Seconds per call of fn over `blocks` blocks of `reps` calls: (best wall, median wall, best
    process CPU time, median process CPU time); the CPU time is robust to other load on a shared machine."""
    wall, cpu = [], []
    for _ in range(blocks):
        t = time.perf_counter()
        c = time.process_time()
        for _ in range(reps):
            fn()
        cpu.append((time.process_time() - c) / reps)
        wall.append((time.perf_counter() - t) / reps)
    return min(wall), float(np.median(wall)), min(cpu), float(np.median(cpu))


def line(name, bm):
    print(f"{name:<58} CPU best {bm[2] * 1e6:8.1f} median {bm[3] * 1e6:8.1f} us | wall best {bm[0] * 1e6:8.1f} "
          f"median {bm[1] * 1e6:8.1f} us", flush=True)


def shuffled_sim(p, sort_every, seed=0):
    s = wl.Simulation(p, seed=0).run(1000).snapshot()   # flowing, mixed state
    q = np.random.default_rng(seed).permutation(s.N)
    return wl.Simulation.from_snapshot(p, wl.Snapshot(s.positions[q], s.velocities[q], s.species[q], s.L,
                                                      s.time, s.step, s.images[q]), sort_every=sort_every)


def bench_params(L=80.0):
    """The flowing bench state's parameters (V0 = 4, a_x = 5, a_y/a_x = 0.5, as bench_engine.py)."""
    return wl.Params(L=L, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--reps", type=int, default=200)
    args = ap.parse_args()
    _warp.init()
    R = args.reps
    p = bench_params(args.L)
    a = wp.zeros(1, dtype=float, device="cpu")
    wp.launch(empty, dim=1, inputs=[a], device="cpu")
    line("empty kernel, wp.launch (dim 1)", timed(lambda: wp.launch(empty, dim=1, inputs=[a], device="cpu"), 2000))
    cmd = wp.launch(empty, dim=1, inputs=[a], device="cpu", record_cmd=True)
    line("empty kernel, recorded command .launch()", timed(cmd.launch, 2000))

    sim = wl.Simulation(p, seed=0).run(1000)
    e = sim.engine
    b0 = e.neighbor_list_builds
    sim.run(2000)
    builds = e.neighbor_list_builds - b0
    print(f"list builds in 2000 flowing steps: {builds} (one per {2000 / max(builds, 1):.0f} steps)")
    line("run(200) per step (the whole host loop)", tuple(t / 200 for t in timed(lambda: sim.run(200), 1, blocks=5)))
    cmds = e._cmds()
    status = e._status.numpy()

    def step_only():  # the step kernel, alternating buffers, no rebuild test on the host
        cmds[e._parity].launch()
        e._parity ^= 1
    # keep the state valid: an even number of calls returns to the same parity; stale list is fine for timing
    line("step kernel alone (recorded command), per step", timed(step_only, 2 * (R // 2)))
    rebuild = e._rebuild.numpy()
    line("host checks of one step (rebuild[0], status[ERR])", timed(lambda: (rebuild[0], status[0]), 20000))
    nl = e._nlist
    x = e._x[e._parity]
    if hasattr(nl, "grid"):     # the hashgrid builder (the cells builder, the CPU default, has no grid)
        line("list build: HashGrid.build alone", timed(lambda: nl.grid.build(x, nl.cell_width, groups=nl.groups),
                                                       R // 4))
    line("list build: launch_build (grid + rows + sort_row + clear)",
         timed(lambda: nl.launch_build(x, e._rebuild, e._status), R // 4))
    line("list build: build() as the host loop calls it (+ status read)",
         timed(lambda: nl.build(x, e._rebuild, e._status), R // 4))
    line("finish kernel (v_n, F, energy; every read-out)", timed(e._finish, R // 4))
    cells = wl.Simulation(p, seed=0, neighbor_builder="cells").run(1000).engine
    xc = cells._x[cells._parity]
    line("list build with the 'cells' builder (launch_build)",
         timed(lambda: cells._nlist.launch_build(xc, cells._rebuild, cells._status), R // 4))
    e._order.sort()
    line("spatial sort (keys + radix sort + gather + copies)", timed(e._order.sort, R // 4))
    e._rebuild.fill_(1)
    e._ensure_list()

    # the step kernel in a shuffled order against the same state sorted
    for label, sort in (("shuffled order", False), ("after one Hilbert sort", True)):
        s2 = shuffled_sim(p, 0)
        if sort:
            s2.engine._order.sort()
        s2.engine._ensure_list()
        c2 = s2.engine._cmds()
        e2 = s2.engine

        def step2():
            c2[e2._parity].launch()
            e2._parity ^= 1
        line(f"step kernel alone, {label}", timed(step2, 2 * (R // 2)))
        x2 = e2._x[e2._parity]
        line(f"list build (launch_build), {label}",
             timed(lambda: e2._nlist.launch_build(x2, e2._rebuild, e2._status), R // 4))
    print(f"load average (1, 5, 15 min): {os.getloadavg()}")


if __name__ == "__main__":
    main()
