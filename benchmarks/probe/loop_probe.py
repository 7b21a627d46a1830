"""CPU: the step kernel and the cells list build launched with one Warp thread per particle (the
engine before 2026-12-16, session 7) against one thread that loops over all particles in index order,
calling the same ``wp.func``s (``kernels.step_serial``, ``kernels.build_cells_serial``: the engine now).

    taskset -c 1 python benchmarks/probe/loop_probe.py [--L 80] [--reps 200] [--rounds 4] [--precision float64]

Warp's CPU backend runs a kernel's threads one after another; each thread is a call of the
kernel's function, which copies the launch's argument structs (22 arguments here, 16 arrays of
56 bytes) into locals and passes the arrays by value to the row sum and ``integrate``.
A loop inside one thread pays that once a launch.  The order of the particles, and so of every
sum, is the same: the probe checks that both kernels give the same x_{n+1} and v_{n+1/2} bit for
bit from the same state, then times single launches alternated (median of the ratios); the third variant is the engine's
``step_serial``, which also skips the scan for the j > i part of each row (``nbr_first``).
"""
import argparse
import time

import numpy as np
import warp as wp

import warplane as wl
from warplane import _warp
from warplane.kernels import get_kernels


def baseline_kernel(k):
    """The CPU step as it was before ``step_serial`` (session 7), each particle scanning its sorted
    row for the j > i part, over ``chunk`` particles a Warp thread: launched with dim = n and chunk 1
    it is the old engine's thread per particle, with dim = 1 and chunk n one thread looping over all.
    It calls the engine's ``wp.func``s."""
    pos, vec2, PP, d = k.pos, k.vec2, k.PairParams, k.dtype
    pfs, first, integ = k.funcs["pair_force_serial_from"], k.funcs["row_first"], k.funcs["integrate"]

    @wp.kernel(module="unique", enable_backward=False)
    def step_scan(x: wp.array(dtype=pos), vh: wp.array(dtype=vec2), species: wp.array(dtype=wp.int8),
                  nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                  V0: wp.array(dtype=d), ax: wp.array(dtype=d), ay: wp.array(dtype=d),
                  n_per_replica: int, L: d, pp: PP, half_dt_m: d, dt: d, x_build: wp.array(dtype=pos),
                  trigger2: d, max_move2: d, max_step2: d, x_out: wp.array(dtype=pos),
                  image: wp.array(dtype=wp.vec2i), rebuild: wp.array(dtype=int), status: wp.array(dtype=int),
                  f_acc: wp.array(dtype=vec2), chunk: int):
        lo = wp.tid() * chunk
        for i in range(lo, wp.min(lo + chunk, x.shape[0])):
            fe = pfs(i, x, nbr, nbr_count, L, pp, f_acc, first(i, nbr, nbr_count))
            integ(i, vec2(fe[0], fe[1]), x[i], vh, species, V0[0], ax[0], ay[0], L, half_dt_m, dt, x_build, trigger2,
                  max_move2, max_step2, x_out, image, rebuild, 0, status)

    return step_scan


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--precision", default="float64")
    a = ap.parse_args()
    _warp.init()
    p = wl.Params(L=a.L, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    sim = wl.Simulation(p, seed=0, precision=a.precision).run(2000)
    e = sim.engine
    k = e._k
    scan_kernel = baseline_kernel(k)
    par = e._parity
    d = k.dtype
    nl = e._nlist
    x_in, x_out = e._x[par], e._x[1 - par]
    base = e._pair_args(x_in, e._vh) + [d(p.dt), nl.x_build, d((0.5 * nl.skin) ** 2), d(1e60), d(1e60)]
    tail = [x_out, e._image, e._rebuild, e._status, e._f_acc]
    variants = {  # name: (kernel, dim, last inputs)
        "per-thread": (scan_kernel, e._N, [1]),             # the engine before: a thread per particle
        "one-thread scan": (scan_kernel, 1, [e._N]),        # one thread, each row's j > i part found by a scan
        "step_serial": (k.step_serial, 1, [nl.first]),      # the engine now: one thread, nbr_first from the build
    }
    # bit for bit from the same state (the velocity is updated in place: restore it between them)
    vh0 = e._vh.numpy().copy()
    out = {}
    for name, (kk, dim, last) in variants.items():
        e._vh.assign(vh0)
        wp.launch(kk, dim=dim, inputs=base + tail + last, device="cpu")
        out[name] = (x_out.numpy().copy(), e._vh.numpy().copy())
    ref = out["per-thread"]
    same = all(np.array_equal(ref[0], o[0]) and np.array_equal(ref[1], o[1]) for o in out.values())
    print(f"N = {e._N}, {a.precision}: the three step variants agree bit for bit: {same}")
    e._vh.assign(vh0)
    if not same:
        raise SystemExit("a step variant differs")
    cmds = {name: wp.launch(kk, dim=dim, inputs=base + tail + last, device="cpu", record_cmd=True)
            for name, (kk, dim, last) in variants.items()}
    # single launches alternated A, B, C, A, B, C ...: each triple sees the same phase of a shared machine
    t = {name: [] for name in cmds}
    for _ in range(a.rounds * a.reps):
        for name, c in cmds.items():
            t0 = time.perf_counter()
            c.launch()
            t[name].append(time.perf_counter() - t0)
    e._vh.assign(vh0)
    t = {name: np.array(v) for name, v in t.items()}
    base_t = t["per-thread"]
    print(f"{len(base_t)} alternated launches each:")
    for name, v in t.items():
        q = v / base_t
        print(f"  {name:>16}: median {np.median(v) * 1e6:6.0f} us (best {v.min() * 1e6:6.0f}); ratio to per-thread "
              f"median {np.median(q):.3f} [quartiles {np.quantile(q, 0.25):.3f}-{np.quantile(q, 0.75):.3f}]",
              flush=True)
    build_ab(e, a.rounds * 20)


def build_ab(e, pairs):
    """The cells build as two launches of a thread per particle against ``build_cells_serial`` (one
    thread, each pair tested once): same rows, counts and row starts, then alternated timings."""
    k, nl = e._k, e._nlist
    d = k.dtype
    x = e._x[e._parity]
    common = [x, nl.groups, nl.dims, d(nl.cell_width), nl.cell_count, nl.cell_members]
    rows = [d(nl.L), d(nl.r_list), nl.nbr, nl.count, nl.first, nl.x_build, e._status]

    def per_thread():
        nl.cell_count.zero_()
        wp.launch(k.bin_particles, dim=e._N, inputs=common + [e._status], device="cpu")
        wp.launch(k.build_list_cells, dim=e._N, inputs=common + rows, device="cpu")

    def one_thread():
        nl.cell_count.zero_()
        wp.launch(k.build_cells_serial, dim=1, inputs=common + rows, device="cpu")

    def listed():  # the rows up to their counts (slots past them are scratch), counts, row starts
        nbr, count = nl.nbr.numpy().copy(), nl.count.numpy().copy()
        nbr[np.arange(nbr.shape[0])[:, None] >= count[None, :]] = -1
        return nbr, count, nl.first.numpy().copy()

    per_thread()
    a = listed()
    one_thread()
    b = listed()
    same = all(np.array_equal(u, v) for u, v in zip(a, b))
    print(f"cells build: one thread (pair-once) == a thread per particle (rows, counts, starts): {same}")
    if not same:
        raise SystemExit("the one-thread build differs")
    ta, tb = [], []
    for _ in range(pairs):
        t = time.perf_counter()
        per_thread()
        t1 = time.perf_counter()
        one_thread()
        t2 = time.perf_counter()
        ta.append(t1 - t)
        tb.append(t2 - t1)
    ta, tb = np.array(ta), np.array(tb)
    q = tb / ta
    print(f"{pairs} alternated builds: per-thread median {np.median(ta) * 1e6:.0f} us (best {ta.min() * 1e6:.0f}), "
          f"one-thread median {np.median(tb) * 1e6:.0f} us (best {tb.min() * 1e6:.0f}); pair ratio one/per median "
          f"{np.median(q):.3f} [quartiles {np.quantile(q, 0.25):.3f}-{np.quantile(q, 0.75):.3f}]", flush=True)


if __name__ == "__main__":
    main()
