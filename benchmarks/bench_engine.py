"""Engine benchmark: steps/s and particle-steps/s of warplane against a naive Warp step, same run.

The naive baseline is the textbook Warp step: drift kernel, ``HashGrid.build`` every step, one
fused force + kick kernel with a HashGrid query per particle (graph-captured on CUDA).
warplane's step: one fused kernel on a Verlet list (skin 0.4) rebuilt only when needed (on CUDA
inside a conditional node of a captured graph).

    python benchmarks/bench_engine.py --device cpu
    python benchmarks/bench_engine.py --device cuda:0 --ensembles 16,64,256 --out DIR
    python benchmarks/bench_engine.py --device cpu --sizes 80 --lammps   # + LAMMPS serial, same run
    python benchmarks/bench_engine.py --device cuda:0 --sizes 80 --ensembles 64 --sort-every 200  # A/B sorting
    python benchmarks/bench_engine.py --device cuda:0 --sizes 80 --ensembles 64 --step-path blocks   # A/B path

``--sort-every K`` runs warplane with spatial sorting every K steps (``sort_every``, warplane.sorting;
default 0 = off, as the engine's default); ``--shuffle`` starts warplane from a randomly permuted
particle order (the lattice start is already spatially ordered), the worst case that sorting repairs.

``--step-path graph|blocks|auto`` picks the engine's CUDA step path (warplane.plan; blocks: one thread
block a replica, many steps a launch; default auto); ``--block-dim B`` its threads per block.

``--lammps`` (CPU) adds LAMMPS, serial, as a second baseline of each single system
(``benchmarks/lammps_baseline.py``; skipped with a note where LAMMPS is not installed).

Prints a table last; writes JSON (and the table) into --out if given.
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

# this checkout's warplane, unless PYTHONPATH names a tree that has one (an A/B of two trees: without
# this test the checkout shadowed the tree asked for, and both sides of an A/B timed the same code)
if not any(os.path.isdir(os.path.join(p, "warplane")) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p):
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import warplane as wl  # noqa: E402
from warplane import _warp  # noqa: E402

RC = 2.0 ** (1.0 / 6.0)
#: timed steps are split into REPEATS consecutive blocks; the tables report the best block (as timeit
#: does: the least disturbed by other load) and the median (set by --repeats)
REPEATS = 1


@wp.kernel
def naive_drift(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), dt: float, L: float):
    i = wp.tid()
    p = x[i] + dt * v[i]
    x[i] = wp.vec3(p[0] - L * wp.floor(p[0] / L), p[1] - L * wp.floor(p[1] / L), 0.0)


@wp.kernel
def naive_force_kick(grid: wp.uint64, x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                     s: wp.array(dtype=float), L: float, dt: float, V0: float, ax: float, ay: float):
    i = wp.tid()
    xi = x[i]
    f = wp.vec3(0.0)
    q = wp.hash_grid_query(grid, xi, RC, 0)
    j = int(0)
    while wp.hash_grid_query_next(q, j):
        if j != i:
            d = xi - x[j]
            d = wp.vec3(d[0] - L * wp.round(d[0] / L), d[1] - L * wp.round(d[1] / L), 0.0)
            r2 = wp.dot(d, d)
            if r2 < RC * RC:
                s6 = 1.0 / (r2 * r2 * r2)
                f += 24.0 * s6 * (2.0 * s6 - 1.0) / r2 * d
    vi = v[i]
    f += wp.vec3(-ax * (vi[0] - s[i] * V0), -ay * vi[1], 0.0)
    v[i] = vi + dt * f


def naive_run(n_side, device, steps):
    L = float(n_side)
    n = n_side * n_side
    g = (np.stack(np.meshgrid(np.arange(n_side), np.arange(n_side)), -1).reshape(-1, 2) + 0.5)
    rng = np.random.default_rng(0)
    x = wp.array(np.column_stack([g, np.zeros(n)]), dtype=wp.vec3, device=device)
    v = wp.array(np.column_stack([rng.normal(size=(n, 2)), np.zeros(n)]), dtype=wp.vec3, device=device)
    s = wp.array(rng.permutation(np.repeat([1.0, -1.0], n // 2)), dtype=float, device=device)
    dims = int(L // RC)
    grid = wp.HashGrid(dims, dims, 1, device=device)
    grid.reserve(n)

    def step():
        wp.launch(naive_drift, n, inputs=[x, v, 0.001, L], device=device)
        grid.build(x, L / dims)
        wp.launch(naive_force_kick, n, inputs=[grid.id, x, v, s, L, 0.001, 4.0, 1.0, 1.0], device=device)

    for _ in range(10):
        step()
    wp.synchronize_device(device)
    if device == "cpu":
        walls, cpus = [], []
        block = max(1, steps // REPEATS)
        for _ in range(REPEATS):
            t = time.perf_counter()
            c = time.process_time()
            for _ in range(block):
                step()
            cpus.append((time.process_time() - c) / block)
            walls.append((time.perf_counter() - t) / block)
        naive_run.cpu_seconds_per_step = min(cpus)
        naive_run.median = float(np.median(walls))
        return min(walls)
    block = 100
    with wp.ScopedCapture(device=device) as cap:
        for _ in range(block):
            step()
    wp.capture_launch(cap.graph)
    wp.synchronize_device(device)
    reps = max(1, steps // block)
    t = time.perf_counter()
    for _ in range(reps):
        wp.capture_launch(cap.graph)
    wp.synchronize_device(device)
    return (time.perf_counter() - t) / (reps * block)


def shuffled(sim, seed=0):
    """The same system restarted from its particles in a random order (each replica within its range)."""
    rng = np.random.default_rng(seed)
    snaps = []
    for s in sim.engine.snapshots():
        q = rng.permutation(s.N)
        snaps.append(wl.Snapshot(s.positions[q], s.velocities[q], s.species[q], s.L, s.time, s.step, s.images[q]))
    e = sim.engine
    eng = type(e).from_snapshots(e.params, snaps, e.seeds, device=e.device, precision=e.precision,
                                 sort_every=e.sort_every, step_path=e.plan)
    return type(sim)._wrap(eng)


def warplane_run(L, device, steps, replicas=1, precision=None, sort_every=0, shuffle=False, step_path="auto",
                 graph_block=None, block_dim=0, cluster=0):
    base = wl.Params(L=float(L), V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    if block_dim or cluster:  # an explicit replica-block plan (warplane.plan)
        from warplane.plan import block_size, plan_for  # noqa: PLC0415

        plan = plan_for(base.N, replicas, device, precision, step_path="blocks", graph_block=graph_block)
        c = cluster or plan.cluster
        step_path = plan.replace(cluster=c, block_dim=block_dim or block_size(base.N, c))
    chunk = {} if graph_block is None else dict(graph_block=graph_block)
    if replicas == 1:
        sim = wl.Simulation(base, device=device, seed=0, precision=precision, sort_every=sort_every,
                            step_path=step_path, **chunk)
    else:
        sim = wl.Ensemble([base.replace(V0=2.0 + 4.0 * r / replicas) for r in range(replicas)],
                          device=device, precision=precision, sort_every=sort_every, step_path=step_path, **chunk)
    if shuffle:
        sim = shuffled(sim)
    sim.run(2000 if device != "cpu" else 200)  # warm-up: flow starts, graphs captured
    wp.synchronize_device(device)
    walls, cpus = [], []
    block = max(1, steps // REPEATS)
    for _ in range(REPEATS):
        t = time.perf_counter()
        c = time.process_time()
        sim.run(block)
        wp.synchronize_device(device)
        walls.append((time.perf_counter() - t) / block)
        cpus.append((time.process_time() - c) / block)
    sim.cpu_seconds_per_step = min(cpus)
    sim.median_seconds_per_step = float(np.median(walls))
    return min(walls), sim


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", default="40,80,160", help="box sides L at density 1 (N = L^2)")
    ap.add_argument("--ensembles", default="", help="replica counts of L = 80 systems, e.g. 16,64,256")
    ap.add_argument("--steps", type=int, default=0, help="timed steps (default: 2000 CPU, 20000 CUDA)")
    ap.add_argument("--precision", default=None)
    ap.add_argument("--repeats", type=int, default=5, help="timed blocks per case: best and median reported")
    ap.add_argument("--out", default=None)
    ap.add_argument("--sort-every", type=int, default=0,
                    help="warplane's sort_every: steps between spatial sorts of the particles (0 = off)")
    ap.add_argument("--shuffle", action="store_true",
                    help="start warplane from a randomly permuted particle order (what sorting repairs)")
    ap.add_argument("--lammps", action="store_true",
                    help="CPU: time LAMMPS (serial, pip install \"lammps[mpi]\") on each single system too")
    ap.add_argument("--step-path", default="auto", choices=("auto", "graph", "blocks"),
                    help="the engine's step path (warplane.plan); default auto")
    ap.add_argument("--block-dim", type=int, default=0,
                    help="threads per replica block: an explicit block plan (default: the plan's, warplane.plan)")
    ap.add_argument("--cluster", type=int, default=0,
                    help="blocks a replica: an explicit block plan (default: the plan's, warplane.plan.cluster_size)")
    ap.add_argument("--graph-block", type=int, default=0,
                    help="steps a CUDA graph block or replica-block launch (default: the engine's graph_block)")
    args = ap.parse_args(argv)
    global REPEATS
    REPEATS = max(1, args.repeats)
    _warp.init()
    dev = wp.get_device(args.device)
    device = dev.alias
    name = dev.name if dev.is_cuda else (platform.processor() or platform.machine())
    steps = args.steps or (2000 if device == "cpu" else 20000)
    rows = []
    order = dict(sort_every=args.sort_every, shuffle=args.shuffle, step_path=args.step_path,
                 graph_block=args.graph_block or None, block_dim=args.block_dim, cluster=args.cluster)
    lammps_note = ""
    if args.lammps:
        import lammps_baseline  # noqa: PLC0415 (beside this file)

        lammps_ok, lammps_note = lammps_baseline.available()
        if device != "cpu":
            lammps_ok, lammps_note = False, "LAMMPS baseline: CPU only"
    for L in [int(s) for s in args.sizes.split(",") if s]:
        n = L * L
        t_naive = naive_run(L, device, steps)
        t_wl, sim = warplane_run(L, device, steps, precision=args.precision, **order)
        rows.append(dict(case=f"single N={n}", N=n, replicas=1, naive_us=t_naive * 1e6, warplane_us=t_wl * 1e6,
                         steps_per_s=1 / t_wl, particle_steps_per_s=n / t_wl, precision=sim.precision,
                         list_builds=sim.neighbor_list_builds, sort_every=args.sort_every,
                         shuffle=args.shuffle, sorts=sim.engine._order.sorts, step_path=sim.engine.plan.path,
                         block_dim=getattr(sim.engine.stepper, "block_dim", None),
                         cluster=getattr(sim.engine.stepper, "cluster", None),
                         naive_cpu_us=getattr(naive_run, "cpu_seconds_per_step", float("nan")) * 1e6,
                         warplane_cpu_us=sim.cpu_seconds_per_step * 1e6,
                         naive_median_us=getattr(naive_run, "median", float("nan")) * 1e6,
                         warplane_median_us=sim.median_seconds_per_step * 1e6))
        if args.lammps and lammps_ok:
            best, med = lammps_baseline.lammps_run(L, steps, REPEATS)
            rows[-1].update(lammps_us=best * 1e6, lammps_median_us=med * 1e6)
        print(rows[-1], flush=True)
    for R in [int(s) for s in args.ensembles.split(",") if s]:
        n = 6400 * R
        st = max(200, steps // max(1, R // 4))
        t_wl, sim = warplane_run(80, device, st, replicas=R, precision=args.precision, **order)
        rows.append(dict(case=f"ensemble {R}x6400", N=n, replicas=R, naive_us=float("nan"), warplane_us=t_wl * 1e6,
                         steps_per_s=1 / t_wl, particle_steps_per_s=n / t_wl, precision=sim.precision,
                         list_builds=sim.neighbor_list_builds, sort_every=args.sort_every,
                         shuffle=args.shuffle, sorts=sim.engine._order.sorts, step_path=sim.engine.plan.path,
                         block_dim=getattr(sim.engine.stepper, "block_dim", None),
                         cluster=getattr(sim.engine.stepper, "cluster", None),
                         warplane_median_us=sim.median_seconds_per_step * 1e6))
        print(rows[-1], flush=True)
    stamp = datetime.date.today().isoformat()
    lines = [f"device: {device} ({name}), warp {wp.__version__}, date {stamp}, timed steps {steps} "
             f"in {REPEATS} blocks (best block reported; medians below); warplane sort_every "
             f"{args.sort_every}{' (0 = off)' if not args.sort_every else ''}"
             f"{', from a shuffled particle order' if args.shuffle else ''}; step path {args.step_path}"
             f"{f', block_dim {args.block_dim}' if args.block_dim else ''}",
             f"{'case':<22} {'naive us/step':>14} {'warplane us/step':>17} {'steps/s':>10} {'particle-steps/s':>17} {'speed-up':>9}"]
    lines[-1] += f" {'path':>7} {'block x cluster':>15}"
    for r in rows:
        sp = r["naive_us"] / r["warplane_us"] if np.isfinite(r["naive_us"]) else float("nan")
        lines.append(f"{r['case']:<22} {r['naive_us']:>14.1f} {r['warplane_us']:>17.2f} {r['steps_per_s']:>10.0f} "
                     f"{r['particle_steps_per_s']:>17.3e} {sp:>9.2f} {r['step_path']:>7} "
                     f"{str(r.get('block_dim')) + ' x ' + str(r.get('cluster')):>15}")
    lines.append("median block, us/step: " + ", ".join(
        f"{r['case']}: naive {r.get('naive_median_us', float('nan')):.1f} / warplane {r['warplane_median_us']:.2f}"
        for r in rows))
    if args.lammps:
        lines.append(lammps_note)
        lines.extend(f"{r['case']}: LAMMPS serial {r['lammps_us']:.1f} us/step (median {r['lammps_median_us']:.1f}); "
                     f"warplane / LAMMPS = {r['warplane_us'] / r['lammps_us']:.2f} (medians "
                     f"{r['warplane_median_us'] / r['lammps_median_us']:.2f})" for r in rows if "lammps_us" in r)
    if device == "cpu":
        lines.append("process CPU time per step (robust to other load on the machine), us: " + ", ".join(
            f"{r['case']}: naive {r['naive_cpu_us']:.0f} / warplane {r['warplane_cpu_us']:.0f}" for r in rows
            if "naive_cpu_us" in r))
        lines.append(f"load average at the end: {os.getloadavg()[0]:.2f}")
    table = "\n".join(lines)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        tail = ((f"_sort{args.sort_every}" if args.sort_every else "") + ("_shuffled" if args.shuffle else "")
                + (f"_{args.step_path}" if args.step_path != "auto" else "")
                + (f"_bd{args.block_dim}" if args.block_dim else "") + (f"_c{args.cluster}" if args.cluster else ""))
        with open(os.path.join(args.out, f"bench_engine_{device.replace(':', '')}{tail}.json"), "w") as fh:
            json.dump(dict(device=device, name=name, date=stamp, sort_every=args.sort_every, shuffle=args.shuffle,
                           rows=rows), fh, indent=1)
        with open(os.path.join(args.out, f"bench_engine_{device.replace(':', '')}{tail}.txt"), "w") as fh:
            fh.write(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
