"""The per-particle part of the CPU step (kicks, drift, tests, wrap, list test) built up piece by piece
in stand-alone kernels at N = 6400, float64, to see what each costs.

    python benchmarks/probe/integrate_probe.py
"""
import time, sys, numpy as np, warp as wp
wp.config.log_level = wp.LOG_WARNING
import warplane as wl
base = wl.Params(L=80.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
sim = wl.Simulation(base, seed=0); sim.run(200)
e = sim.engine; nl = e._nlist
F = wp.float64
V3 = wp.vec2d  # positions (warplane.kernels: pos = vec2)

def make(build_test, wrap, tests, params, plain=False):
    @wp.kernel
    def kern(x: wp.array(dtype=V3), vh: wp.array(dtype=wp.vec2d), species: wp.array(dtype=wp.int8),
             V0: wp.array(dtype=F), ax: wp.array(dtype=F), ay: wp.array(dtype=F), L: F, h: F, dt: F,
             x_build: wp.array(dtype=V3), trigger2: F, max_step2: F, x_out: wp.array(dtype=V3),
             image: wp.array(dtype=wp.vec2i), rebuild: wp.array(dtype=int), status: wp.array(dtype=int)):
        i = wp.tid()
        a_x = F(1.0)
        a_y = F(0.5)
        w = F(4.0)
        if wp.static(params):
            a_x = ax[0]
            a_y = ay[0]
            w = F(species[i]) * V0[0]
        v = vh[i]
        u = (v[0] + h * (a_x * w)) / (F(1.0) + a_x * h)
        vv = v[1] / (F(1.0) + a_y * h)
        u = u + h * (-a_x * (u - w))
        vv = vv + h * (-a_y * vv)
        vh[i] = wp.vec2d(u, vv)
        xi = x[i]
        nx = xi[0] + dt * u
        ny = xi[1] + dt * vv
        if wp.static(tests):
            move2 = dt * dt * (u * u + vv * vv)
            if wp.static(plain):
                if not (wp.abs(nx) + wp.abs(ny) < F(1.0e30)):
                    status[1] = 1
                if move2 > max_step2:
                    status[2] = 1
            else:
                if not (wp.abs(nx) + wp.abs(ny) < F(1.0e30)):
                    wp.atomic_or(status, 0, 1)
                if move2 > max_step2:
                    wp.atomic_or(status, 0, 2)
        if wp.static(wrap):
            kx = int(0)
            if nx < F(0.0):
                nx = nx + L
                kx = -1
            elif nx >= L:
                nx = nx - L
                kx = 1
            if ny < F(0.0):
                ny = ny + L
            elif ny >= L:
                ny = ny - L
            if kx != 0:
                img = image[i]
                image[i] = wp.vec2i(img[0] + kx, img[1])
        x_out[i] = V3(nx, ny)
        if wp.static(build_test):
            xb = x_build[i]
            dx = wp.abs(nx - xb[0])
            dy = wp.abs(ny - xb[1])
            if dx * dx + dy * dy > trigger2:
                rebuild[0] = 1
    return kern

p = base
x, xo = e._x[e._parity], e._x[1 - e._parity]
args = [x, e._vh, e._species, e._V0, e._ax, e._ay, F(p.L), F(0.0005), F(p.dt), nl.x_build, F(0.04), F(0.0625), xo,
        e._image, e._rebuild, e._status]
for name, flags in [("bare kicks+drift", (0, 0, 0, 0)), ("+params", (0, 0, 0, 1)), ("+tests", (0, 0, 1, 1)),
                    ("+wrap", (0, 1, 1, 1)), ("+build test", (1, 1, 1, 1)), ("all, plain stores", (1, 1, 1, 1, 1))]:
    k = make(*[bool(f) for f in flags])
    c = wp.launch(k, dim=e._N, inputs=args, record_cmd=True)
    c.launch(); best = 1e9
    for _ in range(5):
        t = time.process_time()
        for _ in range(200): c.launch()
        best = min(best, (time.process_time() - t) / 200)
    print(f"{name:18s} {best * 1e6:.0f} us ({best / e._N * 1e9:.1f} ns a particle)")
