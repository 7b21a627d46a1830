"""The integrator of the kernels: the velocity-Verlet halves with the trapezoidal friction, and the step kernels.

The equation of motion is the paper's eq. (cov) (Ikeda, Wada & Hayakawa, EPL 99, 68005; see
:mod:`warplane.params`):

    m dv_i/dt = -a_x (u_i - s_i V0) e_x - a_y v_i e_y - sum_j dphi(|x_i - x_j|)/dx_i

integrated by velocity Verlet with dt.  Per axis, with friction a (a_x for x, a_y for y), drive
target w (s V0 for x, 0 for y), h = a dt / (2m) and the conservative force F:

    v_{n+1/2} = v_n + dt/(2m) [F(x_n) - a (v_n - w)]                       (explicit half-kick)
    x_{n+1}   = x_n + dt v_{n+1/2}                                           (drift)
    v_{n+1}   = [v_{n+1/2} + dt/(2m) (F(x_{n+1}) + a w)] / (1 + h)           (implicit half-kick)

The friction is thus integrated by the trapezoidal rule: the scheme is second order in dt, exact
for a free particle up to O(dt^3) per step, and the friction part is stable for any a dt
(the free-particle map v -> w + (v - w)(1 - h)/(1 + h) contracts for every h > 0).

One fused kernel (:func:`step`) does, per particle, the force at x_n from the neighbour list, the
implicit half-kick that completes v_n (:func:`implicit_kick`), the next explicit half-kick and the
drift into the other position buffer (:func:`integrate`, which the replica blocks call too).  The
state carried between steps is therefore (x_n, v_{n-1/2}); ``finish`` computes v_n (and F_n,
per-particle energy) at x_n without advancing, ``half_step_velocity`` inverts the implicit half-kick
(v_{n-1/2} from v_n, to start from a given state).  On the CPU the step is :func:`step_serial`: one
Warp thread that runs the particles in index order and evaluates each pair once
(``pair_force_serial_from``); elsewhere each particle sums its full row, a thread per particle.

Argument layout of the pair kernels ``step``, ``finish`` and ``half_step_velocity``: the same leading
arguments (x, a velocity array, species, nbr, nbr_count, V0, ax, ay, n_per_replica, L, PairParams,
dt/2m; built in one place, ``Engine._pair_args`` in engine.py), then each kernel's own.
"""


import functools
import types

import warp as wp

from .access import _VEC2_ACCESS, ldi, ldi8
from .forces import _row_funcs, _types
from .status import ERR_FAST, ERR_NONFINITE, ST_ERROR, ST_UNSAFE

__all__ = []


@functools.cache
def _integrate_funcs(dtype):
    """The per-particle update of one precision: a namespace of ``implicit_kick`` and ``integrate``."""
    vec3, vec2, PairParams, min_image = _types(dtype)
    load2, store2 = _VEC2_ACCESS[dtype]
    pos = vec2  # positions (x, y) in [0, L)

    @wp.func
    def implicit_kick(vh: dtype, f: dtype, a: dtype, w: dtype, half_dt_m: dtype):
        """v_{n} = [v_{n-1/2} + dt/(2m)(F + a w)] / (1 + a dt/(2m))."""
        return (vh + half_dt_m * (f + a * w)) / (dtype(1.0) + a * half_dt_m)

    @wp.func
    def integrate(i: int, fe: vec2, xi: pos, vh: wp.array(dtype=vec2),
                  species: wp.array(dtype=wp.int8), V0r: dtype, a_x: dtype, a_y: dtype, L: dtype,
                  half_dt_m: dtype, dt: dtype,
                  x_build: wp.array(dtype=pos), trigger2: dtype, max_move2: dtype, max_step2: dtype,
                  x_out: wp.array(dtype=pos), image: wp.array(dtype=wp.vec2i), rebuild: wp.array(dtype=int),
                  rslot: int, status: wp.array(dtype=int)):
        """Given F(x_n) = fe and x_n = xi: complete v_n, half-kick to v_{n+1/2}, drift to x_{n+1},
        wrap, tests (particle i, of a replica whose V0, a_x, a_y are ``V0r``, ``a_x``, ``a_y``: read once
        by the caller); returns the position stored in x_out[i] and whether the particle crossed the
        list's trigger.  The rebuild request is raised in ``rebuild[rslot]`` for rslot >= 0 (0 for the
        launch-per-step kernels); :func:`run_blocks` passes -1 and folds the returned flags of its
        replica's threads into the step's barrier instead.

        Requests a list rebuild when x_{n+1} is farther than sqrt(trigger2) from its position at
        the last build (trigger = skin/2 when the request is checked every step; on CUDA it is
        checked every k steps and trigger = skin/2 - (k - 1) max_move, with steps longer than
        max_move flagged in status[ST_UNSAFE] so that the caller redoes the block checking every step).
        Particle i's v_{n-1/2}, species and position at the last build are read here, after the force
        (read before the force loop in the replica blocks, so that their latency would overlap the
        gathers, they made the block kernel slower: docs/performance.md)."""
        v = load2(vh, i)
        sp = ldi8(species, i)
        xb = load2(x_build, i)
        w = dtype(sp) * V0r
        # complete v_n (implicit half-kick), then the explicit half-kick to v_{n+1/2}
        u = implicit_kick(v[0], fe[0], a_x, w, half_dt_m)
        vv = implicit_kick(v[1], fe[1], a_y, dtype(0.0), half_dt_m)
        u = u + half_dt_m * (fe[0] - a_x * (u - w))
        vv = vv + half_dt_m * (fe[1] - a_y * vv)
        store2(vh, i, vec2(u, vv))
        nx = xi[0] + dt * u
        ny = xi[1] + dt * vv
        # NaN/inf test without wp.isfinite (a library call on CPU): a NaN fails
        # every comparison and an infinite velocity makes the sum infinite; nx, ny carry u, vv
        if not (wp.abs(nx) + wp.abs(ny) < dtype(1.0e30)):
            wp.atomic_or(status, ST_ERROR, ERR_NONFINITE)
            x_out[i] = xi
            return xi, False
        move2 = dt * dt * (u * u + vv * vv)
        if move2 > max_step2:
            wp.atomic_or(status, ST_ERROR, ERR_FAST)
        if move2 > max_move2:
            status[ST_UNSAFE] = 1
        # wrap into [0, L) and count images; a step is shorter than MAX_STEP << L (checked above,
        # a longer one stops the run), so one shift of L suffices
        kx = int(0)
        ky = int(0)
        if nx < dtype(0.0):
            nx = nx + L
            kx = -1
            if nx >= L:  # -tiny + L rounds to L: stay at 0 in this image
                nx = dtype(0.0)
                kx = 0
        elif nx >= L:
            nx = nx - L
            kx = 1
        if ny < dtype(0.0):
            ny = ny + L
            ky = -1
            if ny >= L:
                ny = dtype(0.0)
                ky = 0
        elif ny >= L:
            ny = ny - L
            ky = 1
        if kx != 0 or ky != 0:
            img = image[i]
            image[i] = wp.vec2i(img[0] + kx, img[1] + ky)
        store2(x_out, i, vec2(nx, ny))
        h = dtype(0.5) * L
        dx = wp.abs(nx - xb[0])
        dy = wp.abs(ny - xb[1])
        if dx > h:
            dx = L - dx
        if dy > h:
            dy = L - dy
        crossed = dx * dx + dy * dy > trigger2
        if crossed and rslot >= 0:
            rebuild[rslot] = 1

        return vec2(nx, ny), crossed

    return types.SimpleNamespace(implicit_kick=implicit_kick, integrate=integrate)


@functools.cache
def _step_kernels(dtype, energy_force):
    """The step kernels of one precision and pair function ``energy_force``: a namespace of ``step``,
    ``step_serial``, ``step_serial_by_tag``, ``finish`` and ``half_step_velocity``."""
    vec3, vec2, PairParams, min_image = _types(dtype)
    load2, store2 = _VEC2_ACCESS[dtype]
    pos = vec2  # positions (x, y) in [0, L)
    rows = _row_funcs(dtype, energy_force)
    pair_force, pair_force_energy = rows.pair_force, rows.pair_force_energy
    pair_force_serial_from = rows.pair_force_serial_from
    kick = _integrate_funcs(dtype)
    implicit_kick, integrate = kick.implicit_kick, kick.integrate

    @wp.kernel(module="unique", enable_backward=False)
    def step(x: wp.array(dtype=pos), vh: wp.array(dtype=vec2), species: wp.array(dtype=wp.int8),
             nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
             V0: wp.array(dtype=dtype), ax: wp.array(dtype=dtype), ay: wp.array(dtype=dtype),
             n_per_replica: int, L: dtype, pp: PairParams,
             half_dt_m: dtype, dt: dtype, x_build: wp.array(dtype=pos), trigger2: dtype, max_move2: dtype,
             max_step2: dtype,
             x_out: wp.array(dtype=pos), image: wp.array(dtype=wp.vec2i), rebuild: wp.array(dtype=int),
             status: wp.array(dtype=int), f_acc: wp.array(dtype=vec2)):
        """One velocity-Verlet step of particle i (module docstring), a thread per particle (CUDA;
        on the CPU where a test asks for full rows): the force at x_n summed over i's full row
        (``f_acc`` unused), then :func:`integrate`; writes x_{n+1}, v_{n+1/2}."""
        i = wp.tid()
        fe = pair_force(i, x, nbr, nbr_count, L, pp, f_acc)
        r = int(0)
        if V0.shape[0] > 1:  # the replica; no integer division for a single system (CPU)
            r = i // n_per_replica
        xn, crossed = integrate(i, vec2(fe[0], fe[1]), load2(x, i), vh, species, V0[r], ax[r], ay[r], L, half_dt_m, dt,
                                x_build, trigger2, max_move2, max_step2, x_out, image, rebuild, 0, status)

    def make_step_serial(by_tag: bool):
        """``step_serial`` (index order) or ``step_serial_by_tag`` (tag order): wp.static reads ``by_tag``."""

        def step_serial(x: wp.array(dtype=pos), vh: wp.array(dtype=vec2), species: wp.array(dtype=wp.int8),
                        nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                        V0: wp.array(dtype=dtype), ax: wp.array(dtype=dtype), ay: wp.array(dtype=dtype),
                        n_per_replica: int, L: dtype, pp: PairParams,
                        half_dt_m: dtype, dt: dtype, x_build: wp.array(dtype=pos), trigger2: dtype, max_move2: dtype,
                        max_step2: dtype,
                        x_out: wp.array(dtype=pos), image: wp.array(dtype=wp.vec2i), rebuild: wp.array(dtype=int),
                        status: wp.array(dtype=int), f_acc: wp.array(dtype=vec2), nbr_first: wp.array(dtype=int),
                        slot: wp.array(dtype=int)):
            """The CPU step: each pair evaluated once (:func:`pair_force_serial_from`), launched as ONE
            Warp thread (dim = 1) that runs the particles in tag order itself: in index order, or, in
            the ``step_serial_by_tag`` variant (particles sorted in memory, :mod:`warplane.sorting`),
            through ``slot[t]``, the slot of the particle tagged t.  Warp's CPU backend runs a
            kernel's threads one after another anyway, but each thread is a call that copies the launch's
            arguments (16 arrays here); the loop pays that once a step (docs/performance.md).  The
            pair-once scheme needs the particles in tag order, which the loop guarantees itself.
            The part of each row of larger tags starts at ``nbr_first[i]``, stored by the list build
            (instead of a scan of the row a step)."""
            for t in range(x.shape[0]):
                i = t
                if wp.static(by_tag):
                    i = ldi(slot, t)
                fe = pair_force_serial_from(i, x, nbr, nbr_count, L, pp, f_acc, nbr_first[i])
                r = int(0)
                if V0.shape[0] > 1:
                    r = i // n_per_replica
                xn, crossed = integrate(i, vec2(fe[0], fe[1]), load2(x, i), vh, species, V0[r], ax[r], ay[r], L,
                                        half_dt_m, dt, x_build, trigger2, max_move2, max_step2, x_out, image, rebuild, 0,
                                        status)

        step_serial.__name__ = step_serial.__qualname__ = "step_serial" + ("_by_tag" if by_tag else "")
        return wp.kernel(module="unique", enable_backward=False)(step_serial)

    step_serial, step_serial_by_tag = make_step_serial(False), make_step_serial(True)

    @wp.kernel(module="unique", enable_backward=False)
    def finish(x: wp.array(dtype=pos), vh: wp.array(dtype=vec2), species: wp.array(dtype=wp.int8),
               nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
               V0: wp.array(dtype=dtype), ax: wp.array(dtype=dtype), ay: wp.array(dtype=dtype),
               n_per_replica: int, L: dtype, pp: PairParams,
               half_dt_m: dtype, v_out: wp.array(dtype=vec2), f_out: wp.array(dtype=vec2),
               e_out: wp.array(dtype=dtype)):
        """v_n, F_n and the per-particle pair energy at x_n, without advancing."""
        i = wp.tid()
        r = i // n_per_replica
        fe = pair_force_energy(i, x, nbr, nbr_count, L, pp, f_out)  # f_out: unused by this variant
        w = dtype(species[i]) * V0[r]
        v = vh[i]
        v_out[i] = vec2(implicit_kick(v[0], fe[0], ax[r], w, half_dt_m),
                        implicit_kick(v[1], fe[1], ay[r], dtype(0.0), half_dt_m))
        f_out[i] = vec2(fe[0], fe[1])
        e_out[i] = fe[2]

    @wp.kernel(module="unique", enable_backward=False)
    def half_step_velocity(x: wp.array(dtype=pos), v: wp.array(dtype=vec2), species: wp.array(dtype=wp.int8),
                           nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                           V0: wp.array(dtype=dtype), ax: wp.array(dtype=dtype), ay: wp.array(dtype=dtype),
                           n_per_replica: int, L: dtype, pp: PairParams,
                           half_dt_m: dtype, vh_out: wp.array(dtype=vec2)):
        """Inverse of the implicit half-kick: v_{n-1/2} from v_n and F(x_n) (to start from a given state)."""
        i = wp.tid()
        r = i // n_per_replica
        fe = pair_force_energy(i, x, nbr, nbr_count, L, pp, vh_out)  # vh_out: unused by this variant
        w = dtype(species[i]) * V0[r]
        vi = v[i]
        a_x = ax[r]
        a_y = ay[r]
        vh_out[i] = vec2(vi[0] * (dtype(1.0) + a_x * half_dt_m) - half_dt_m * (fe[0] + a_x * w),
                         vi[1] * (dtype(1.0) + a_y * half_dt_m) - half_dt_m * fe[1])

    return types.SimpleNamespace(step=step, step_serial=step_serial, step_serial_by_tag=step_serial_by_tag,
                                 finish=finish, half_step_velocity=half_step_velocity)
