"""How fast a bare neighbour-row loop runs on the CPU next to the step kernel (N = 6400, float64):
full rows in a plain loop, the same loop over vec2 positions (issue 14's "vec2 instead of vec3 with
z = 0" lever), each pair once with a branch on j > i, and warplane's step kernel (pair once, unrolled
and masked, plus the kicks, drift and tests).

    python benchmarks/probe/pair_loop_probe.py
"""
import time
from typing import Any

import numpy as np
import warp as wp
wp.config.log_level = wp.LOG_WARNING
import warplane as wl
from warplane.kernels import get_kernels
base = wl.Params(L=80.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
sim = wl.Simulation(base, seed=0); sim.run(200)
e = sim.engine; e._ensure_list(); nl = e._nlist
x = e._x[e._parity]; N = e._N
cnt = nl.count.numpy(); print("mean row", cnt.mean(), "cap", nl.capacity)

@wp.func
def wca_pair(xi: Any, xj: Any, L: wp.float64):
    """(F_x, F_y) of a WCA pair, minimum image, zero beyond the cut-off (branch-free)."""
    dx = xi[0] - xj[0]
    dy = xi[1] - xj[1]
    h = wp.float64(0.5) * L
    dx = wp.where(dx > h, dx - L, wp.where(dx < -h, dx + L, dx))
    dy = wp.where(dy > h, dy - L, wp.where(dy < -h, dy + L, dy))
    r2 = dx * dx + dy * dy
    inv = wp.float64(1.0) / r2
    s6 = inv * inv * inv
    ff = wp.float64(24.0) * s6 * (wp.float64(2.0) * s6 - wp.float64(1.0)) * inv
    ff = wp.where(r2 < wp.float64(1.2599), ff, wp.float64(0.0))
    return wp.vec2d(ff * dx, ff * dy)


@wp.kernel
def rows_only(x: wp.array(dtype=Any), nbr: wp.array2d(dtype=int), cnt: wp.array(dtype=int), L: wp.float64,
              out: wp.array(dtype=wp.vec2d)):
    """Full rows, a plain loop (positions vec3d or vec2d)."""
    i = wp.tid()
    xi = x[i]
    f = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    for k in range(cnt[i]):
        f += wca_pair(xi, x[nbr[k, i]], L)
    out[i] = f


for _v in (wp.vec3d, wp.vec2d):
    wp.overload(rows_only, {"x": wp.array(dtype=_v)})


@wp.kernel
def rows_half(x: wp.array(dtype=wp.vec2d), nbr: wp.array2d(dtype=int), cnt: wp.array(dtype=int), L: wp.float64,
              out: wp.array(dtype=wp.vec2d)):
    """Each pair once (j > i), the reaction scattered to j (valid on the CPU's in-order threads)."""
    i = wp.tid()
    xi = x[i]
    f = wp.vec2d(wp.float64(0.0), wp.float64(0.0))
    acc = out[i]
    for k in range(cnt[i]):
        j = nbr[k, i]
        if j > i:
            t = wca_pair(xi, x[j], L)
            f += t
            out[j] = out[j] - t
    out[i] = acc + f


out = wp.zeros(N, dtype=wp.vec2d)
cmd_step = e._cmds()[e._parity]
def t(f, reps=200):
    f(); best = 1e9
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(reps): f()
        best = min(best, (time.process_time() - t0) / reps)
    return best * 1e6
L = wp.float64(80.0)
x2 = x  # the engine's positions are vec2d (since 2026-12-17); the vec3d copy with z = 0 is the old layout
x = wp.array(np.column_stack([x2.numpy(), np.zeros(N)]), dtype=wp.vec3d)
out2 = wp.zeros(N, dtype=wp.vec2d)
for _ in range(3):  # alternated: this VM's speed drifts between phases
    a = t(lambda: wp.launch(rows_only, dim=N, inputs=[x, nl.nbr, nl.count, L, out]))
    b = t(lambda: wp.launch(rows_only, dim=N, inputs=[x2, nl.nbr, nl.count, L, out2]))
    print(f"rows_only (full row, plain loop) us: vec3 {a:.0f}, vec2 {b:.0f} (vec2/vec3 {b / a:.3f})")
print("vec2 forces bitwise equal to vec3:", np.array_equal(out.numpy(), out2.numpy()))
print("rows_half (pair once) us", t(lambda: wp.launch(rows_half, dim=N, inputs=[x2, nl.nbr, nl.count, L, out])))
import copy
print("warplane step kernel us (state advances)", t(lambda: (cmd_step.launch())))
