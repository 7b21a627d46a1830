"""Warp kernels of warplane: pair force, friction + drive, the velocity-Verlet halves, reductions.

The kernels hold no policy (when to rebuild, what to record): see ``neighbors.py`` and
``engine.py``.  One set of kernels is generated per floating-point precision (float32 or
float64) and pair potential by :func:`get_kernels`; every kernel works on a batch of R independent
replicas of n particles each (particle i belongs to replica i // n), so a single system is the case
R = 1.

Positions are vec2 (x, y): 8 (float32) or 16 (float64) bytes a particle instead of the 12 or 24 of
a vec3 with z = 0, so a cache line holds more neighbours; the scattered gathers read them with one
vector load on CUDA (:func:`load2_f32`).  The ``hashgrid`` builder lifts them into a vec3 copy
for ``wp.HashGrid`` (:func:`lift_positions`); checkpoints keep their (N, 3) ``x`` with z = 0.

Integrator (paper eq. cov, velocity Verlet with dt).  Per axis, with friction a (a_x for x, a_y for
y), drive target w (s V0 for x, 0 for y), h = a dt / (2m) and the conservative force F:

    v_{n+1/2} = v_n + dt/(2m) [F(x_n) - a (v_n - w)]                       (explicit half-kick)
    x_{n+1}   = x_n + dt v_{n+1/2}                                           (drift)
    v_{n+1}   = [v_{n+1/2} + dt/(2m) (F(x_{n+1}) + a w)] / (1 + h)           (implicit half-kick)

The friction is thus integrated by the trapezoidal rule: the scheme is second order in dt, exact
for a free particle up to O(dt^3) per step, and the friction part is stable for any a dt
(the free-particle map v -> w + (v - w)(1 - h)/(1 + h) contracts for every h > 0).

One fused kernel (:func:`step`) does, per particle, the force at x_n from the neighbour list, the
implicit half-kick that completes v_n, the next explicit half-kick and the drift into the other
position buffer.  The state carried between steps is therefore (x_n, v_{n-1/2}); ``finish``
computes v_n (and F_n, per-particle energy) at x_n without advancing.  On the CPU the step is
:func:`step_serial`: one Warp thread that runs the particles in index order and evaluates each pair
once (:func:`pair_force_serial_from`), and the cells build is :func:`build_cells_serial`, one thread
testing each pair once; elsewhere each particle sums its full row, a thread per particle.

Pair potential: every pair kernel calls ``energy_force(r2, pp)``, one ``wp.func`` per potential
(``_pair_funcs``: -dphi/dr / r and phi of r^2) chosen when the kernels are generated
(``get_kernels(dtype, potential)``), so the hot loop has no branch on the potential and WCA/LJ run
the same floating-point operations as before the seam existed.  Its parameters travel as one struct,
``PairParams`` (cut-off^2, shift, epsilon, sigma, sigma^2, kappa; :func:`pair_params` builds it from a
Params).  The host-side twin (numpy phi, -dphi/dr, default cut-off) is :mod:`warplane.potentials`.

Argument layout of the pair kernels ``step``, ``finish`` and ``half_step_velocity``: the same leading
arguments (x, a velocity array, species, nbr, nbr_count, V0, ax, ay, n_per_replica, L, PairParams,
dt/2m; built in one place, ``Engine._pair_args`` in engine.py), then each kernel's own.
"""


import functools

import warp as wp

from .potentials import POTENTIALS

__all__ = ["get_kernels", "get_block_kernel", "ERR_NONFINITE", "ERR_FAST", "THERMO_COLUMNS"]

#: Error bits of the status array.
ERR_NONFINITE = wp.constant(1)  # a position or velocity became NaN/inf
ERR_FAST = wp.constant(2)  # a particle moved more than max_step in one step (the integration blew up)
#: status array layout (int32): [error_bits, list_overflow, list_max_count, cell_overflow,
#: cell_max_count, unsafe]; the rebuild request lives in its own one-element array (the condition of
#: a conditional CUDA-graph node).
ST_ERROR = wp.constant(0)
ST_OVERFLOW = wp.constant(1)
ST_MAXCOUNT = wp.constant(2)
ST_CELL_OVERFLOW = wp.constant(3)
ST_CELL_MAXCOUNT = wp.constant(4)
ST_UNSAFE = wp.constant(5)  # a step longer than max_move: a list checked only every k steps may be stale
ST_SIZE = 6

#: Columns of the per-replica thermo sums of :func:`sum_kinetic` (float64, one row per replica):
#: sum u^2, sum v^2, sum s u, sum u, sum v, total pair energy.
THERMO_COLUMNS = ("sum_u2", "sum_v2", "sum_su", "sum_u", "sum_v", "pair_energy")
TH_SUM_U2 = wp.constant(0)
TH_SUM_V2 = wp.constant(1)
TH_SUM_SU = wp.constant(2)
TH_SUM_U = wp.constant(3)
TH_SUM_V = wp.constant(4)
TH_PAIR_ENERGY = wp.constant(5)


class _Kernels:
    """Namespace of kernels for one precision (and one pair potential)."""


# vec2 elements (positions, velocities) as ONE vector load or store on CUDA (ld/st.global.v2.f32,
# .v2.f64): Warp's vector types are aligned to their element, so ``a[i]`` of a vec2 array compiles to
# two scalar accesses.  An element of a Warp allocation sits at i * stride from its 256-byte aligned
# start, a multiple of 8 (16 for float64), so the vector access is aligned (the engine's arrays are
# whole allocations, never offset views).  The byte offset is an unsigned 32-bit product (see
# ``_LDI32`` below: every array of a run is smaller than 2^31 bytes).  The same values as ``a[i]``, bit
# for bit; on the CPU the same offset and two scalar accesses (instead of ``a[i]``, whose wp::index also
# wraps negative indices: dropping it, with the int32 accessors below, took 10-15 % off the CPU step at
# N = 6400, docs/performance.md, session 24).  Used in the step's hot path: the scattered gathers of the
# row sums and list builds, the CPU's pair-once scatter into f_acc, and the per-particle position and
# velocity reads and writes of :func:`integrate`.
_LOAD2 = """
#if defined(__CUDA_ARCH__)
const {c}2 p = *reinterpret_cast<const {c}2*>(reinterpret_cast<const char*>(a.data) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[0]));
return wp::vec_t<2, {c}>(p.x, p.y);
#else
const {c}* p = reinterpret_cast<const {c}*>(reinterpret_cast<const char*>(a.data) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[0]));
return wp::vec_t<2, {c}>(p[0], p[1]);
#endif
"""
_STORE2 = """
#if defined(__CUDA_ARCH__)
*reinterpret_cast<{c}2*>(reinterpret_cast<char*>(a.data) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[0])) = make_{c}2(v[0], v[1]);
#else
{c}* p = reinterpret_cast<{c}*>(reinterpret_cast<char*>(a.data) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[0]));
p[0] = v[0];
p[1] = v[1];
#endif
"""


@wp.func_native(_LOAD2.format(c="float"))
def load2_f32(a: wp.array(dtype=wp.vec2f), i: int) -> wp.vec2f:
    """a[i] of a float32 vec2 array, one 8-byte load on CUDA."""
    ...


@wp.func_native(_LOAD2.format(c="double"))
def load2_f64(a: wp.array(dtype=wp.vec2d), i: int) -> wp.vec2d:
    """a[i] of a float64 vec2 array, one 16-byte load on CUDA."""
    ...


@wp.func_native(_STORE2.format(c="float"))
def store2_f32(a: wp.array(dtype=wp.vec2f), i: int, v: wp.vec2f):
    """a[i] = v for a float32 vec2 array, one 8-byte store on CUDA."""
    ...


@wp.func_native(_STORE2.format(c="double"))
def store2_f64(a: wp.array(dtype=wp.vec2d), i: int, v: wp.vec2d):
    """a[i] = v for a float64 vec2 array, one 16-byte store on CUDA."""
    ...


# int32 elements (neighbour rows, cell lists, counts) at an unsigned 32-bit byte offset, on every device.  Warp's
# ``a[i]`` wraps negative indices and forms the offset in 64 bits: ~8 instructions a 1-d access and ~14 a
# 2-d one, on every row entry, cell member and count of the step's and the build's hot loops (sm_90 SASS,
# benchmarks/probe/sass_count.py).  Every array of a run is smaller than 2^31 bytes (warplane.limits
# before a run; NeighborList when its arrays grow), so the product k * stride0 + i * stride1 of valid
# indices fits 32 bits: the same element with two integer multiply-adds.  Indices must be in range
# (no wrap of negative ones).  The CPU's loops (:func:`step_serial`, :func:`build_cells_serial`) use them
# too: the same element, fewer instructions than wp::index.
_LDI32 = """
return *reinterpret_cast<const int*>(reinterpret_cast<const char*>(a.data) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[0]));
"""
_LDI32_2D = """
return *reinterpret_cast<const int*>(reinterpret_cast<const char*>(a.data) + (static_cast<unsigned int>(k) * static_cast<unsigned int>(a.strides[0]) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[1])));
"""
_STI32_2D = """
*reinterpret_cast<int*>(reinterpret_cast<char*>(a.data) + (static_cast<unsigned int>(k) * static_cast<unsigned int>(a.strides[0]) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[1]))) = v;
"""


_STI32 = """
*reinterpret_cast<int*>(reinterpret_cast<char*>(a.data) + static_cast<unsigned int>(i) * static_cast<unsigned int>(a.strides[0])) = v;
"""


@wp.func_native(_STI32)
def sti(a: wp.array(dtype=int), i: int, v: int):
    """a[i] = v for an int32 array (0 <= i < a.shape[0]), a 32-bit offset."""
    ...


@wp.func_native(_LDI32)
def ldi(a: wp.array(dtype=int), i: int) -> int:
    """a[i] of an int32 array (0 <= i < a.shape[0]), a 32-bit offset."""
    ...


@wp.func_native(_LDI32.replace("const int*", "const signed char*"))
def ldi8(a: wp.array(dtype=wp.int8), i: int) -> wp.int8:
    """a[i] of an int8 array (the species; 0 <= i < a.shape[0]), a 32-bit offset."""
    ...


@wp.func_native(_LDI32_2D)
def ldi2(a: wp.array2d(dtype=int), k: int, i: int) -> int:
    """a[k, i] of a 2-d int32 array (indices in range), a 32-bit offset."""
    ...


@wp.func_native(_STI32_2D)
def sti2(a: wp.array2d(dtype=int), k: int, i: int, v: int):
    """a[k, i] = v for a 2-d int32 array (indices in range), a 32-bit offset."""
    ...


# 1/x of a float32 on CUDA without the division's slow-path test.  nvcc's IEEE reciprocal (``1.0f / x``,
# __frcp_rn) is MUFU.RCP and one Newton step, r + r (1 - x r), taken when 2^-126 <= |x| < 2^126; outside
# that range (zero, subnormals, huge values) it branches to a library call.  The branch costs four
# instructions and a convergence barrier a pair in the force loop, and keeps nvcc from interleaving the
# pairs of a round (sm_90 SASS, benchmarks/probe/sass_count.py).  This is the fast path alone, the same
# instructions, so for every x in that range the same correctly rounded bits as ``1.0f / x`` (and as the
# CPU's division; tests/device_checks.py).  The pair potentials call it with r^2 (WCA, LJ) or r (Yukawa),
# in the range for every pair the force counts: below it two particles would be 10^-19 sigma apart, in a
# core whose force stops the run on the step-length test long before, and r^2 <= L^2 / 2 above.  r^2 = 0
# (a masked slot reading i's own position) gives NaN instead of inf here; both are masked to an exact zero
# by the cut-off select.
_RCP32 = """
#if defined(__CUDA_ARCH__)
float r;
asm("rcp.approx.ftz.f32 %0, %1;" : "=f"(r) : "f"(x));
const float e = fmaf(x, r, -1.0f);
return fmaf(r, -e, r);
#else
return 1.0f / x;
#endif
"""


@wp.func_native(_RCP32)
def rcp_f32(x: wp.float32) -> wp.float32:
    """1 / x of a float32 for x with its exponent in [-126, 126) (the fast path of CUDA's IEEE division)."""
    ...


@wp.func
def rcp_f64(x: wp.float64) -> wp.float64:
    """1 / x of a float64 (the division)."""
    return wp.float64(1.0) / x


@wp.func
def div_f32(x: wp.float32) -> wp.float32:
    """1 / x of a float32 (the division)."""
    return wp.float32(1.0) / x


#: The reciprocal of each precision (the pair potentials' 1/r^2 and 1/r): the replica blocks' (fast
#: path of the division) and the other kernels' (the division).
_RCP = {wp.float32: rcp_f32, wp.float64: rcp_f64}
_DIV = {wp.float32: div_f32, wp.float64: rcp_f64}

#: The vector load and store of each precision.
_VEC2_ACCESS = {wp.float32: (load2_f32, store2_f32), wp.float64: (load2_f64, store2_f64)}

@functools.cache
def _types(dtype):
    """Vector types, the pair-potential parameter struct and the helpers of one precision."""
    vec3 = wp.vec3d if dtype == wp.float64 else wp.vec3f
    vec2 = wp.vec2d if dtype == wp.float64 else wp.vec2f

    @wp.struct
    class PairParams:
        """Parameters of the pair potential (absolute units, cast to the run's precision).  Every
        potential reads the fields it needs; adding a potential with a parameter of its own adds a
        field here and in :func:`pair_params`."""
        rc2: dtype       # squared cut-off radius
        shift: dtype     # -phi(r_c), added to the pair energy (not to the force)
        epsilon: dtype
        sigma: dtype
        sigma2: dtype
        kappa: dtype     # Yukawa inverse screening length (0 for the others)

    @wp.func
    def min_image(d: dtype, L: dtype):
        """Minimum image of a difference of two coordinates in [0, L) (|d| < L), branch-free: d - L
        where d > L/2, d + L (as d - (-L), the same IEEE operation) where d < -L/2, else d -- one test
        of |d| and the sign of d copied onto L (a bit operation) instead of two tests and two sums."""
        h = dtype(0.5) * L
        return wp.where(wp.abs(d) > h, d - wp.copysign(L, d), d)

    return vec3, vec2, PairParams, min_image


def pair_params(k, p):
    """The :class:`PairParams` struct of kernels ``k`` for a Params-like ``p`` (cut-off, sigma,
    epsilon, energy shift, kappa)."""
    d = k.dtype
    s = k.PairParams()
    s.rc2 = d(p.cutoff ** 2)
    s.shift = d(p.energy_shift)
    s.epsilon = d(p.epsilon)
    s.sigma = d(p.sigma)
    s.sigma2 = d(p.sigma ** 2)
    s.kappa = d(getattr(p, "kappa", None) or 0.0)
    return s


@functools.cache
def _pair_funcs(dtype, fast_rcp: bool = False):
    """One ``wp.func`` per pair potential: (r^2, PairParams) -> (-dphi/dr / r, phi(r) unshifted).
    The host-side twin of each (numpy phi and -dphi/dr, default cut-off) is in
    :mod:`warplane.potentials`; tests/test_potentials.py checks that the two agree.

    ``fast_rcp``: the reciprocals through :func:`rcp_f32` (float32; the same bits as the division in
    its range) instead of the division -- for the replica-block kernel, where it pays; the graph path's
    ``step`` kernel keeps the division, which is faster there (an H100, 2026-12-25: one system 7.2-7.3
    against 8.5-8.7 µs/step, benchmarks/probe/cluster_chunk_ab.sh)."""
    _, _, PairParams, _ = _types(dtype)
    rcp = _RCP[dtype] if fast_rcp else _DIV[dtype]
    tag = "_rcp" if fast_rcp else ""

    def lj_pair(r2: dtype, pp: PairParams):
        """phi = 4 eps [(s/r)^12 - (s/r)^6] (WCA and LJ)."""
        inv_r2 = rcp(r2)
        s2 = pp.sigma2 * inv_r2
        s6 = s2 * s2 * s2
        ff = dtype(24.0) * pp.epsilon * s6 * (dtype(2.0) * s6 - dtype(1.0)) * inv_r2
        e = dtype(4.0) * pp.epsilon * s6 * (s6 - dtype(1.0))
        return ff, e

    def yukawa_pair(r2: dtype, pp: PairParams):
        """phi = eps (s/r) exp(-kappa (r - s)); -dphi/dr = phi (1/r + kappa)."""
        r = wp.sqrt(r2)
        inv_r = rcp(r)
        e = pp.epsilon * pp.sigma * wp.exp(-pp.kappa * (r - pp.sigma)) * inv_r
        ff = e * (inv_r + pp.kappa) * inv_r
        return ff, e

    for f in (lj_pair, yukawa_pair):  # one Warp function a variant (the same signature: distinct names)
        f.__name__ = f.__qualname__ = f.__name__ + tag
    lj_pair, yukawa_pair = wp.func(lj_pair), wp.func(yukawa_pair)
    funcs = {"wca": lj_pair, "lj": lj_pair, "yukawa": yukawa_pair}
    assert set(funcs) == set(POTENTIALS), "kernels._pair_funcs and potentials.POTENTIAL_TABLE must list the same potentials"
    return funcs


def get_kernels(dtype, potential: str = "wca") -> _Kernels:
    """Kernels specialised to ``wp.float32`` or ``wp.float64`` and to one pair potential (a name of
    :data:`warplane.potentials.POTENTIALS`); compiled on first use, then cached.  Potentials that share
    a ``wp.func`` (WCA and LJ) share their kernels."""
    funcs = _pair_funcs(dtype)
    if potential not in funcs:
        raise ValueError(f"unknown potential {potential!r}; one of {tuple(funcs)}")
    return _get_kernels(dtype, funcs[potential], _pair_funcs(dtype, fast_rcp=True)[potential])


@functools.cache
def _get_kernels(dtype, energy_force, block_energy_force=None) -> _Kernels:
    """The kernels of one precision and pair function ``energy_force``; ``block_energy_force`` (default:
    the same) is the one :func:`get_block_kernel` builds the replica-block kernel with."""
    vec3, vec2, PairParams, min_image = _types(dtype)
    load2, store2 = _VEC2_ACCESS[dtype]
    ns = _Kernels()
    pos = vec2  # positions (x, y) in [0, L)
    ns.dtype, ns.vec3, ns.vec2, ns.pos, ns.PairParams = dtype, vec3, vec2, pos, PairParams
    ns.thermo_columns = THERMO_COLUMNS

    @wp.func
    def pair_terms(xi: pos, xj: pos, L: dtype, pp: PairParams, valid: bool):
        """(F_x, F_y, phi unshifted) of the pair, zero beyond the cut-off or if not ``valid``;
        branch-free so that the CPU loop does not mispredict on the cut-off test."""
        dx = min_image(xi[0] - xj[0], L)
        dy = min_image(xi[1] - xj[1], L)
        r2 = dx * dx + dy * dy
        # -dphi/dr / r and phi of the potential these kernels are generated for
        ff, e = energy_force(r2, pp)
        inside = (r2 < pp.rc2) and valid
        ff = wp.where(inside, ff, dtype(0.0))
        e = wp.where(inside, e, dtype(0.0))
        return vec3(ff * dx, ff * dy, e), inside

    def make_row_sum(name: str, serial: bool, energy: bool):
        """The one neighbour-row loop, generated in three variants (``serial`` and ``energy`` are
        compile-time constants: ``wp.static`` drops the code of the other variants):

        * ``full_row_sum`` (serial = energy = False, through ``pair_force``): the force on i summed
          over its whole row (paper eq. wca for WCA); any backend, the CUDA step.
        * ``full_row_sum_energy`` (energy = True, through ``pair_force_energy``): also half of i's
          pair energy, phi(r) + shift (phi(r_c) + shift = 0), in the third component; ``finish`` and
          ``half_step_velocity``.
        * ``pair_force_serial_from`` (serial = True): when particles run one after another in index
          order (:func:`step_serial`, the CPU) each pair is evaluated once, at its smaller index,
          which adds it to its own force and subtracts it from f_acc[j] of the later particle j.
          When thread i runs, every pair (j < i, i) is already in f_acc[i], so the force on i is
          complete; f_acc is zero before and after the launch.  Rows are sorted (sort_row), so the
          j > i entries are the row's tail, from position ``first`` on (:func:`row_first`; the
          builders store it per particle in ``nbr_first``).  The other variants ignore ``first``.

        Returns (F_x, F_y, energy or 0).  ``f_acc`` is read and written by the serial variant only
        (the others may be passed any vec2 array).  The full-row loop is unrolled by 4: four
        independent gathers in flight (latency-bound on GPUs); the serial one by 2 (the CPU).
        Entries past the row's end are masked to exact zeros (their scatter subtracts zero), so every
        sum is the plain sequential one over the row in index order, whatever the unroll, build time
        or builder: trajectories stay independent of the rebuild schedule, bit for bit."""

        def row_sum(i: int, x: wp.array(dtype=pos), nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                    L: dtype, pp: PairParams, f_acc: wp.array(dtype=vec2), first: int):
            xi = load2(x, i)
            fx = dtype(0.0)
            fy = dtype(0.0)
            e = dtype(0.0)
            cap = nbr.shape[0]
            m = wp.min(ldi(nbr_count, i), cap)
            if wp.static(serial):
                # the CPU's pair-once sum: two entries an iteration (the compiler pairs them in one SIMD
                # register; 7 % faster than four here, whose masked slots are mostly idle in a j > i tail
                # of ~4 entries)
                acc = load2(f_acc, i)
                fx = acc[0]
                fy = acc[1]
                for kb in range(first, m, 2):
                    k1 = wp.min(kb + 1, cap - 1)
                    j0 = ldi2(nbr, kb, i)
                    j1 = ldi2(nbr, k1, i)
                    t0, in0 = pair_terms(xi, load2(x, j0), L, pp, True)
                    t1, in1 = pair_terms(xi, load2(x, j1), L, pp, kb + 1 < m)
                    fx += t0[0]
                    fy += t0[1]
                    fx += t1[0]
                    fy += t1[1]
                    store2(f_acc, j0, load2(f_acc, j0) - vec2(t0[0], t0[1]))
                    store2(f_acc, j1, load2(f_acc, j1) - vec2(t1[0], t1[1]))
                store2(f_acc, i, vec2(dtype(0.0), dtype(0.0)))
            else:
                for kb in range(0, m, 4):
                    k1 = wp.min(kb + 1, cap - 1)
                    k2 = wp.min(kb + 2, cap - 1)
                    k3 = wp.min(kb + 3, cap - 1)
                    j0 = ldi2(nbr, kb, i)
                    j1 = ldi2(nbr, k1, i)
                    j2 = ldi2(nbr, k2, i)
                    j3 = ldi2(nbr, k3, i)
                    x0 = load2(x, j0)
                    x1 = load2(x, j1)
                    x2 = load2(x, j2)
                    x3 = load2(x, j3)
                    t0, in0 = pair_terms(xi, x0, L, pp, True)
                    t1, in1 = pair_terms(xi, x1, L, pp, kb + 1 < m)
                    t2, in2 = pair_terms(xi, x2, L, pp, kb + 2 < m)
                    t3, in3 = pair_terms(xi, x3, L, pp, kb + 3 < m)
                    fx += t0[0]
                    fy += t0[1]
                    fx += t1[0]
                    fy += t1[1]
                    fx += t2[0]
                    fy += t2[1]
                    fx += t3[0]
                    fy += t3[1]
                    if wp.static(energy):
                        if in0:
                            e += dtype(0.5) * (t0[2] + pp.shift)
                        if in1:
                            e += dtype(0.5) * (t1[2] + pp.shift)
                        if in2:
                            e += dtype(0.5) * (t2[2] + pp.shift)
                        if in3:
                            e += dtype(0.5) * (t3[2] + pp.shift)
            return vec3(fx, fy, e)

        row_sum.__name__ = row_sum.__qualname__ = name  # one Warp function per variant
        return wp.func(row_sum)

    @wp.func
    def row_first(i: int, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int)):
        """The position in i's sorted row of its first neighbour j > i (the row's length if none)."""
        m = wp.min(ldi(nbr_count, i), nbr.shape[0])
        first = int(0)
        while first < m and ldi2(nbr, first, i) < i:
            first += 1
        return first

    full_rows = make_row_sum("full_row_sum", serial=False, energy=False)
    full_rows_energy = make_row_sum("full_row_sum_energy", serial=False, energy=True)
    pair_force_serial_from = make_row_sum("pair_force_serial_from", serial=True, energy=False)

    @wp.func
    def pair_force(i: int, x: wp.array(dtype=pos), nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   L: dtype, pp: PairParams, f_acc: wp.array(dtype=vec2)):
        """The force on i summed over its whole row (``f_acc`` unused)."""
        return full_rows(i, x, nbr, nbr_count, L, pp, f_acc, 0)

    @wp.func
    def pair_force_energy(i: int, x: wp.array(dtype=pos), nbr: wp.array2d(dtype=int),
                          nbr_count: wp.array(dtype=int), L: dtype, pp: PairParams, f_acc: wp.array(dtype=vec2)):
        """The force on i over its whole row and half its pair energy (``f_acc`` unused)."""
        return full_rows_energy(i, x, nbr, nbr_count, L, pp, f_acc, 0)

    @wp.func
    def sort_row(nbr: wp.array2d(dtype=int), i: int, start: int, count: int):
        """Insertion sort of particle i's neighbours at row positions [start, count) by index (start
        0: the whole row).  The force sum then runs over j in increasing order whatever the build time
        or builder, so trajectories do not depend on the rebuild schedule (bitwise), nor on the
        replica batch."""
        m = wp.min(count, nbr.shape[0])
        for a in range(start + 1, m):
            key = ldi2(nbr, a, i)
            b = a - 1
            while b >= start:
                nb = ldi2(nbr, b, i)
                if nb <= key:
                    break
                sti2(nbr, b + 1, i, nb)
                b -= 1
            sti2(nbr, b + 1, i, key)

    @wp.func
    def append_near(i: int, xi: pos, j: int, xj: pos, valid: bool, L: dtype, r2max: dtype,
                    nbr: wp.array2d(dtype=int), c: int):
        """Append j (its position ``xj`` already gathered) to i's row if ``valid`` and j != i is within
        the list radius; returns the new count (which may exceed the row capacity: the excess is
        counted, not stored)."""
        if valid and j != i:
            dx = min_image(xi[0] - xj[0], L)
            dy = min_image(xi[1] - xj[1], L)
            if dx * dx + dy * dy < r2max:
                if c < nbr.shape[0]:
                    sti2(nbr, c, i, j)
                return c + 1
        return c

    @wp.func
    def add_candidate(i: int, xi: pos, j: int, x: wp.array(dtype=pos), L: dtype, r2max: dtype,
                      nbr: wp.array2d(dtype=int), c: int):
        """:func:`append_near` of particle j, gathered here."""
        return append_near(i, xi, j, load2(x, j), True, L, r2max, nbr, c)

    @wp.func
    def finish_row(i: int, xi: pos, c: int, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int)):
        """Sort the row, store its count, the position of its first j > i (:func:`row_first`) and
        the reference position, report an overflow."""
        sort_row(nbr, i, 0, c)
        nbr_count[i] = c
        nbr_first[i] = row_first(i, nbr, nbr_count)
        x_build[i] = xi
        if c > nbr.shape[0]:   # the max count is read only after an overflow (NeighborList.grow)
            status[ST_OVERFLOW] = 1
            wp.atomic_max(status, ST_MAXCOUNT, c)
        return 0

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
        gathers, they made the block kernel 25-33 % slower on an H100: 2026-12-25,
        benchmarks/results/2026-12-25_h100_session25/flag_ab)."""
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
        # NaN/inf test without wp.isfinite (a library call on CPU, 10 ns per particle): a NaN fails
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
        if V0.shape[0] > 1:  # the replica; no integer division for a single system (CPU: ~10 ns a particle)
            r = i // n_per_replica
        xn, crossed = integrate(i, vec2(fe[0], fe[1]), load2(x, i), vh, species, V0[r], ax[r], ay[r], L, half_dt_m, dt,
                                x_build, trigger2, max_move2, max_step2, x_out, image, rebuild, 0, status)

    @wp.kernel(module="unique", enable_backward=False)
    def step_serial(x: wp.array(dtype=pos), vh: wp.array(dtype=vec2), species: wp.array(dtype=wp.int8),
                    nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                    V0: wp.array(dtype=dtype), ax: wp.array(dtype=dtype), ay: wp.array(dtype=dtype),
                    n_per_replica: int, L: dtype, pp: PairParams,
                    half_dt_m: dtype, dt: dtype, x_build: wp.array(dtype=pos), trigger2: dtype, max_move2: dtype,
                    max_step2: dtype,
                    x_out: wp.array(dtype=pos), image: wp.array(dtype=wp.vec2i), rebuild: wp.array(dtype=int),
                    status: wp.array(dtype=int), f_acc: wp.array(dtype=vec2), nbr_first: wp.array(dtype=int)):
        """The CPU step: each pair evaluated once (:func:`pair_force_serial_from`), launched as ONE
        Warp thread (dim = 1) that runs the particles in index order itself.  Warp's CPU backend runs a
        kernel's threads one after another anyway, but each thread is a call that copies the launch's
        arguments (16 arrays here); the loop pays that once a step (~18 % of the step at N = 6400,
        docs/performance.md).  The pair-once scheme needs the particles in index order, which the
        loop now guarantees itself.  The j > i part of each row starts at ``nbr_first[i]``, stored by
        the list build (scanning the row for it cost ~8 % of the step)."""
        for i in range(x.shape[0]):
            fe = pair_force_serial_from(i, x, nbr, nbr_count, L, pp, f_acc, nbr_first[i])
            r = int(0)
            if V0.shape[0] > 1:
                r = i // n_per_replica
            xn, crossed = integrate(i, vec2(fe[0], fe[1]), load2(x, i), vh, species, V0[r], ax[r], ay[r], L, half_dt_m,
                                    dt, x_build, trigger2, max_move2, max_step2, x_out, image, rebuild, 0, status)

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

    @wp.kernel(module="unique", enable_backward=False)
    def lift_positions(x: wp.array(dtype=pos), x3: wp.array(dtype=vec3)):
        """x3[i] = (x, y, 0): the points ``wp.HashGrid.build`` takes."""
        i = wp.tid()
        xi = x[i]
        x3[i] = vec3(xi[0], xi[1], dtype(0.0))

    @wp.kernel(module="unique", enable_backward=False)
    def build_list(grid: wp.uint64, x: wp.array(dtype=pos), group: wp.array(dtype=int), L: dtype,
                   r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int)):
        """Verlet list nbr[k, i]: every j != i of the same replica within r_list (minimum image)."""
        tid = wp.tid()
        i = wp.hash_grid_point_id(grid, tid)
        xi = x[i]
        g = group[i]
        c = int(0)
        r2max = r_list * r_list
        q = wp.hash_grid_query(grid, vec3(xi[0], xi[1], dtype(0.0)), r_list, g)
        j = int(0)
        while wp.hash_grid_query_next(q, j):
            c = add_candidate(i, xi, j, x, L, r2max, nbr, c)
        finish_row(i, xi, c, nbr, nbr_count, nbr_first, x_build, status)

    # ---- cell-list builder: kernels only, so that it can run inside a conditional CUDA-graph node
    # (HashGrid.build allocates memory, which a conditional graph body may not do).
    @wp.func
    def wrap_cell(c: int, dims: int):
        """A cell coordinate c in [-1, dims] wrapped into [0, dims) (periodic): (c + dims) % dims with
        two selects instead of an integer division."""
        return wp.where(c < 0, c + dims, wp.where(c >= dims, c - dims, c))

    @wp.func
    def bin_one(i: int, x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), status: wp.array(dtype=int)):
        """Append particle i to its cell (cell_count must be zero before).  Cell indices are clamped:
        inside a captured CUDA block that blew up (the block is then redone or reported) positions run
        far outside [0, L), and an unclamped index would write outside the cell arrays."""
        xi = load2(x, i)
        cx = wp.clamp(int(xi[0] / cell_width), 0, dims - 1)
        cy = wp.clamp(int(xi[1] / cell_width), 0, dims - 1)
        c = (ldi(group, i) * dims + cy) * dims + cx
        slot = wp.atomic_add(cell_count, c, 1)
        if slot < cell_members.shape[1]:
            sti2(cell_members, c, slot, i)
        else:   # the max is read only after an overflow (NeighborList.grow)
            status[ST_CELL_OVERFLOW] = 1
            wp.atomic_max(status, ST_CELL_MAXCOUNT, slot + 1)
        return 0

    @wp.func
    def row_from_cells(i: int, x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                       cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: dtype,
                       r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                       nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int)):
        """Particle i's row of the Verlet list from the 3 x 3 surrounding cells (periodic)."""
        xi = load2(x, i)
        cx = wp.clamp(int(xi[0] / cell_width), 0, dims - 1)
        cy = wp.clamp(int(xi[1] / cell_width), 0, dims - 1)
        base = ldi(group, i) * dims * dims
        ccap = cell_members.shape[1]
        r2max = r_list * r_list
        c = int(0)
        for oy in range(-1, 2):
            yy = wrap_cell(cy + oy, dims)
            for ox in range(-1, 2):
                xx = wrap_cell(cx + ox, dims)
                cell = base + yy * dims + xx
                m = wp.min(ldi(cell_count, cell), ccap)
                # four members at a time, all four gathered before any is appended: a store into the
                # row between two gathers would keep the compiler from issuing the next gather early
                # (latency-bound on GPUs).  Slots past the cell's count (clamped into the array: a
                # stale index or 0, never out of range) are gathered but not appended, so the row
                # gets the same candidates in the same order as one member at a time.
                for s in range(0, m, 4):
                    j0 = ldi2(cell_members, cell, s)
                    j1 = ldi2(cell_members, cell, wp.min(s + 1, ccap - 1))
                    j2 = ldi2(cell_members, cell, wp.min(s + 2, ccap - 1))
                    j3 = ldi2(cell_members, cell, wp.min(s + 3, ccap - 1))
                    x0 = load2(x, j0)
                    x1 = load2(x, j1)
                    x2 = load2(x, j2)
                    x3 = load2(x, j3)
                    c = append_near(i, xi, j0, x0, True, L, r2max, nbr, c)
                    c = append_near(i, xi, j1, x1, s + 1 < m, L, r2max, nbr, c)
                    c = append_near(i, xi, j2, x2, s + 2 < m, L, r2max, nbr, c)
                    c = append_near(i, xi, j3, x3, s + 3 < m, L, r2max, nbr, c)
        finish_row(i, xi, c, nbr, nbr_count, nbr_first, x_build, status)
        return 0

    @wp.kernel(module="unique", enable_backward=False)
    def bin_particles(x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                      cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int),
                      status: wp.array(dtype=int)):
        """Append each particle to its cell (:func:`bin_one`)."""
        bin_one(wp.tid(), x, group, dims, cell_width, cell_count, cell_members, status)

    @wp.kernel(module="unique", enable_backward=False)
    def build_list_cells(x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                         cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: dtype,
                         r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                         nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos), status: wp.array(dtype=int)):
        """Verlet list nbr[k, i] from the 3 x 3 surrounding cells (periodic), same result set as build_list."""
        row_from_cells(wp.tid(), x, group, dims, cell_width, cell_count, cell_members, L, r_list, nbr, nbr_count,
                       nbr_first, x_build, status)

    @wp.kernel(module="unique", enable_backward=False)
    def build_cells_serial(x: wp.array(dtype=pos), group: wp.array(dtype=int), dims: int, cell_width: dtype,
                           cell_count: wp.array(dtype=int), cell_members: wp.array2d(dtype=int), L: dtype,
                           r_list: dtype, nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                           nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos),
                           status: wp.array(dtype=int)):
        """The CPU cell-list build in one launch of ONE thread (dim = 1), each pair tested once.

        Bins the particles (:func:`bin_one`, in index order, so each cell lists its members in
        increasing order), then visits them in index order: i tests only the candidates j > i of its
        3 x 3 cells (each cell's tail, scanned from its end down to the first j <= i, so the j < i
        members cost one comparison a cell, not one each), appends the close ones to its own row and
        then itself to each of their rows.  Row j thus receives its entries i < j in increasing order
        before j's own turn, which appends (and sorts) the j' > j part behind them: every row comes
        out sorted, with the same entries as :func:`build_list_cells` and ``build_list`` (the distance
        test is symmetric in i, j exactly), and its j > i start (``nbr_first``) is known without a
        scan.  Half the distance tests of a per-particle build (the builders' :func:`add_candidate`)
        and a quarter of its sorting.  Counts past the capacity are counted, not stored, and reported
        as an overflow, as :func:`finish_row` does (the caller grows the list and builds again)."""
        n = x.shape[0]
        cap = nbr.shape[0]
        ccap = cell_members.shape[1]
        r2max = r_list * r_list
        for i in range(n):
            bin_one(i, x, group, dims, cell_width, cell_count, cell_members, status)
            sti(nbr_count, i, 0)
        for i in range(n):
            xi = load2(x, i)
            c0 = ldi(nbr_count, i)  # the entries j < i, appended in increasing order by the particles before i
            c = c0
            cx = wp.clamp(int(xi[0] / cell_width), 0, dims - 1)
            cy = wp.clamp(int(xi[1] / cell_width), 0, dims - 1)
            base = ldi(group, i) * dims * dims
            for oy in range(-1, 2):
                yy = wrap_cell(cy + oy, dims)
                for ox in range(-1, 2):
                    xx = wrap_cell(cx + ox, dims)
                    cell = base + yy * dims + xx
                    # the cell's members are in index order (binned in index order above): its j > i
                    # are its tail, scanned from the end down to the first j <= i
                    s = wp.min(ldi(cell_count, cell), ccap) - 1
                    while s >= 0:
                        j = ldi2(cell_members, cell, s)
                        if j <= i:
                            break
                        c = add_candidate(i, xi, j, x, L, r2max, nbr, c)
                        s -= 1
            sort_row(nbr, i, c0, c)
            sti(nbr_count, i, c)
            sti(nbr_first, i, wp.min(c0, cap))
            for k in range(c0, wp.min(c, cap)):
                j = ldi2(nbr, k, i)
                cj = ldi(nbr_count, j)
                if cj < cap:
                    sti2(nbr, cj, j, i)
                sti(nbr_count, j, cj + 1)
        for i in range(n):
            c = ldi(nbr_count, i)
            store2(x_build, i, load2(x, i))
            if c > cap:
                status[ST_OVERFLOW] = 1
                wp.atomic_max(status, ST_MAXCOUNT, c)

    @wp.kernel(module="unique", enable_backward=False)
    def clear_rebuild(rebuild: wp.array(dtype=int)):
        rebuild[0] = 0

    # ---- reductions (per replica, float64 accumulators) -------------------------------------
    @wp.kernel(module="unique", enable_backward=False)
    def sum_kinetic(v: wp.array(dtype=vec2), species: wp.array(dtype=wp.int8), e_pair: wp.array(dtype=dtype),
                    n_per_replica: int, out: wp.array2d(dtype=wp.float64)):
        """Per replica, the columns THERMO_COLUMNS: [sum u^2, sum v^2, sum s u, sum u, sum v, sum pair
        energy]."""
        i = wp.tid()
        r = i // n_per_replica
        vi = v[i]
        u = wp.float64(vi[0])
        w = wp.float64(vi[1])
        wp.atomic_add(out, r, TH_SUM_U2, u * u)
        wp.atomic_add(out, r, TH_SUM_V2, w * w)
        wp.atomic_add(out, r, TH_SUM_SU, wp.float64(species[i]) * u)
        wp.atomic_add(out, r, TH_SUM_U, u)
        wp.atomic_add(out, r, TH_SUM_V, w)
        wp.atomic_add(out, r, TH_PAIR_ENERGY, wp.float64(e_pair[i]))

    @wp.kernel(module="unique", enable_backward=False)
    def strip_counts(x: wp.array(dtype=pos), species: wp.array(dtype=wp.int8), n_per_replica: int,
                     strip_width: dtype, n_strips: int, counts: wp.array3d(dtype=int)):
        """counts[r, axis, strip*2 + (s<0)]: particles per strip of width sigma, strips parallel to x
        (axis 0, binned in y) and parallel to y (axis 1, binned in x) -- paper eq. def-phi."""
        i = wp.tid()
        r = i // n_per_replica
        xi = x[i]
        sp = int(0)
        if species[i] < wp.int8(0):
            sp = 1
        by = wp.min(int(xi[1] / strip_width), n_strips - 1)
        bx = wp.min(int(xi[0] / strip_width), n_strips - 1)
        wp.atomic_add(counts, r, 0, by * 2 + sp, 1)
        wp.atomic_add(counts, r, 1, bx * 2 + sp, 1)

    @wp.kernel(module="unique", enable_backward=False)
    def strip_order(counts: wp.array3d(dtype=int), out: wp.array3d(dtype=wp.float64)):
        """out[r, axis, 0] += |n+ - n-| / (n+ + n-) over non-empty strips, out[r, axis, 1] += 1."""
        r, a, s = wp.tid()
        npl = counts[r, a, 2 * s]
        nmi = counts[r, a, 2 * s + 1]
        if npl + nmi > 0:
            wp.atomic_add(out, r, a, 0, wp.float64(wp.abs(npl - nmi)) / wp.float64(npl + nmi))
            wp.atomic_add(out, r, a, 1, wp.float64(1.0))

    @wp.kernel(module="unique", enable_backward=False)
    def spread_rebuild(rebuild: wp.array(dtype=int), rflag: wp.array(dtype=int)):
        """A pending rebuild request (rebuild[0]) becomes every replica's own flag."""
        r = wp.tid()
        if rebuild[0] != 0:
            rflag[r] = 1

    @wp.kernel(module="unique", enable_backward=False)
    def gather_rebuild(rflag: wp.array(dtype=int), rebuild: wp.array(dtype=int)):
        """Any replica's pending flag becomes the request rebuild[0]; the flags are cleared."""
        r = wp.tid()
        if rflag[r] != 0:
            rebuild[0] = 1
            rflag[r] = 0

    for name, obj in list(locals().items()):
        if isinstance(obj, wp.Kernel):
            setattr(ns, name, obj)
    # the functions that :func:`get_block_kernel` composes into its kernel (and the probes in benchmarks/probe)
    ns.energy_force = energy_force
    ns.block_energy_force = block_energy_force or energy_force
    ns.funcs = dict(pair_force=pair_force, pair_force_serial_from=pair_force_serial_from,
                    row_first=row_first,
                    integrate=integrate, bin_one=bin_one, pair_terms=pair_terms, row_from_cells=row_from_cells)
    return ns


@wp.func_native("""
#if defined(__CUDA_ARCH__)
__syncthreads();
#endif
""")
def block_sync():
    """Barrier of the CUDA thread block (``__syncthreads``: every thread of the block waits, and the
    global-memory writes made before it are visible to all of the block's threads after it).  A no-op
    on the CPU, where a replica of :func:`get_block_kernel` is one thread."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__) && (__CUDA_ARCH__ >= 900)
asm volatile("barrier.cluster.arrive.release;" ::: "memory");
asm volatile("barrier.cluster.wait.acquire;" ::: "memory");
#elif defined(__CUDA_ARCH__)
__syncthreads();
#endif
""")
def cluster_sync():
    """Barrier of a CUDA thread-block cluster (sm_90: ``barrier.cluster`` arrive with release, wait
    with acquire semantics, so that the writes of every block of the cluster before it are visible to
    all of the cluster's threads after it).  A no-op on the CPU."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return __syncthreads_or(pred);
#else
return pred;
#endif
""")
def block_sync_or(pred: int) -> int:
    """Barrier of the CUDA thread block that also returns 1 if ``pred`` is non-zero for any of its
    threads, else 0 (``__syncthreads_or``: no memory round trip).  On the CPU, where a replica of
    :func:`get_block_kernel` is one thread: ``pred`` != 0."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
__shared__ int warplane_flags[3];
if (op == 0)
    return warplane_flags[slot];
if (op == 1) {
    warplane_flags[slot] = 0;
    return 0;
}
#if (__CUDA_ARCH__ >= 900)
if (c > 1) {
    const unsigned int a = static_cast<unsigned int>(__cvta_generic_to_shared(&warplane_flags[slot]));
    for (int rank = 0; rank < c; ++rank) {
        unsigned int ra;
        asm volatile("mapa.shared::cluster.u32 %0, %1, %2;" : "=r"(ra) : "r"(a), "r"(rank));
        asm volatile("st.shared::cluster.u32 [%0], %1;" :: "r"(ra), "r"(1) : "memory");
    }
    return 0;
}
#endif
warplane_flags[slot] = 1;
return 0;
#else
return 0;
#endif
""")
def cluster_flag(op: int, slot: int, c: int) -> int:
    """The replica blocks' rebuild flags in shared memory, three slots a block (CUDA; on the CPU, where
    a replica is one thread and no cluster is used, 0): ``op`` 0 reads this block's ``slot``, 1 clears
    it, 2 raises it in every block of the thread's cluster of ``c`` blocks (sm_90 distributed shared
    memory, ``mapa`` + ``st.shared::cluster``, visible after the next cluster barrier:
    :func:`cluster_sync`'s release / acquire)."""
    ...


def get_block_kernel(k: _Kernels, block_dim: int, cluster: int = 1, regs: int = 0):
    """The replica-block kernel ``run_blocks`` of kernels ``k``, compiled for CUDA thread blocks of
    ``block_dim`` threads (``__launch_bounds__``) and, for ``cluster`` > 1, clusters of that many
    blocks (one replica a cluster, synchronised with :func:`cluster_sync`); cached.

    ``regs`` > 0 compiles the kernel with ``__maxnreg__(regs)`` (registers a thread,
    at most 65536 / block_dim) instead of ``__launch_bounds__(block_dim)``."""
    if regs and not 0 < regs <= 65536 // block_dim:
        raise ValueError(f"regs must be in 1..{65536 // block_dim} for {block_dim} threads a block, got {regs}")
    return _block_kernel(k.dtype, k.block_energy_force, int(block_dim), int(cluster), int(regs))


@functools.cache
def _block_kernel(dtype, energy_force, block_dim: int, cluster: int, regs: int = 0):
    k = _get_kernels(dtype, energy_force)
    sync = cluster_sync if cluster > 1 else block_sync
    vec2, pos, PairParams = k.vec2, k.pos, k.PairParams
    pair_force = k.funcs["pair_force"]
    load2, _ = _VEC2_ACCESS[dtype]
    integrate = k.funcs["integrate"]
    bin_one = k.funcs["bin_one"]
    row_from_cells = k.funcs["row_from_cells"]

    @wp.func
    def block_rebuild(r: int, lane: int, bd: int, n: int, x: wp.array(dtype=pos), group: wp.array(dtype=int),
                      dims: int, cell_width: dtype, cell_count: wp.array(dtype=int),
                      cell_members: wp.array2d(dtype=int), L: dtype, r_list: dtype, nbr: wp.array2d(dtype=int),
                      nbr_count: wp.array(dtype=int), nbr_first: wp.array(dtype=int), x_build: wp.array(dtype=pos),
                      status: wp.array(dtype=int)):
        """Replica r's Verlet list by its own block: clear its cells, bin its particles, build their
        rows (:func:`bin_one`, :func:`row_from_cells`: the same rows as the ``cells`` builder)."""
        c0 = r * dims * dims
        for c in range(c0 + lane, c0 + dims * dims, bd):
            cell_count[c] = 0
        sync()
        for i in range(r * n + lane, (r + 1) * n, bd):
            bin_one(i, x, group, dims, cell_width, cell_count, cell_members, status)
        sync()
        for i in range(r * n + lane, (r + 1) * n, bd):
            row_from_cells(i, x, group, dims, cell_width, cell_count, cell_members, L, r_list, nbr, nbr_count,
                           nbr_first, x_build, status)
        sync()
        return 0

    @wp.func
    def block_step(r: int, lane: int, bd: int, x: wp.array(dtype=pos), vh: wp.array(dtype=vec2),
                   species: wp.array(dtype=wp.int8), nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   V0r: dtype, a_x: dtype, a_y: dtype, n: int,
                   L: dtype, pp: PairParams, half_dt_m: dtype, dt: dtype, x_build: wp.array(dtype=pos),
                   trigger2: dtype, max_move2: dtype, max_step2: dtype, x_out: wp.array(dtype=pos),
                   image: wp.array(dtype=wp.vec2i), rflag: wp.array(dtype=int), status: wp.array(dtype=int),
                   f_acc: wp.array(dtype=vec2)):
        """One step of replica r's particles (its V0, a_x, a_y read once a launch): exactly the ``step``
        kernel's arithmetic per particle (full-row :func:`pair_force`, :func:`integrate`); returns 1 if
        one of this thread's particles crossed the list's trigger, else 0: on a cluster the caller ORs
        it over the replica at the step's barriers, in one block the crossing raises rflag[r] itself
        (:func:`run_blocks`)."""
        crossed_any = int(0)
        rslot = r  # one block: the crossing raises rflag[r] itself; a cluster: the caller ORs the returns
        if wp.static(cluster > 1):
            rslot = -1
        for i in range(r * n + lane, (r + 1) * n, bd):
            fe = pair_force(i, x, nbr, nbr_count, L, pp, f_acc)
            xi = load2(x, i)
            xn, crossed = integrate(i, vec2(fe[0], fe[1]), xi, vh, species, V0r, a_x, a_y, L, half_dt_m, dt,
                                    x_build, trigger2, max_move2, max_step2, x_out, image, rflag, rslot, status)
            if crossed:
                crossed_any = 1
        return crossed_any

    options = dict(cluster_dim=cluster) if cluster > 1 else {}
    if regs:
        options["cuda_max_registers"] = regs
    else:
        options["launch_bounds"] = block_dim

    @wp.kernel(module="unique", enable_backward=False, grid_stride=False, **options)
    def run_blocks(x0: wp.array(dtype=pos), x1: wp.array(dtype=pos), vh: wp.array(dtype=vec2),
                   species: wp.array(dtype=wp.int8), nbr: wp.array2d(dtype=int), nbr_count: wp.array(dtype=int),
                   V0: wp.array(dtype=dtype), ax: wp.array(dtype=dtype), ay: wp.array(dtype=dtype), n: int,
                   L: dtype, pp: PairParams, half_dt_m: dtype, dt: dtype, x_build: wp.array(dtype=pos),
                   trigger2: dtype, max_step2: dtype, image: wp.array(dtype=wp.vec2i), rflag: wp.array(dtype=int),
                   status: wp.array(dtype=int), f_acc: wp.array(dtype=vec2), group: wp.array(dtype=int),
                   dims: int, cell_width: dtype, cell_count: wp.array(dtype=int),
                   cell_members: wp.array2d(dtype=int), r_list: dtype, nbr_first: wp.array(dtype=int), steps: int,
                   parity: int, bd: int):
        """``steps`` velocity-Verlet steps of every replica, ``bd`` threads a replica (one thread
        block, or a cluster of blocks; on the CPU bd = 1: one thread a replica), with no launch
        between steps.

        Each step is the ``step`` kernel's, particle by particle (so the trajectory is the same, bit
        for bit, up to the compiler's contraction of the same expressions); the list test is the exact
        one of a launch per step (trigger = skin/2, checked after every step) and a replica whose
        particle crossed it rebuilds its own list, in its block, before its next step.  A replica's
        threads synchronise with :func:`block_sync` (or :func:`cluster_sync`) only; replicas never
        wait for one another.  Positions
        ping-pong between x0 and x1 starting from x[parity]; the caller folds the replicas' pending
        flags into the rebuild request after the launch (``gather_rebuild``)."""
        tid = wp.tid()
        r = tid // bd
        lane = tid - r * bd
        big = dtype(1.0e30)
        V0r = V0[r]
        a_x = ax[r]
        a_y = ay[r]
        # the replica's pending rebuild.  One block: rflag[r], raised by its crossing particles
        # (integrate), read after each step's barrier and cleared when taken.  A cluster: from rflag[r] at
        # the start, then each block's OR of its threads' crossings (__syncthreads_or) raised in slot
        # s % 3 of every block's shared flags (distributed shared memory, ordered by the cluster barrier)
        # and read from its own -- no global round trip a step on the cluster barrier's critical path
        # (for one block the global read's latency is hidden by the multiprocessor's other block: the
        # shared flags measured 4 % slower at 256 replicas, docs/performance.md, 2026-12-25); written
        # back to rflag[r] at the end for gather_rebuild
        pend = rflag[r]
        lead = lane % wp.static(block_dim) == 0
        if wp.static(cluster > 1):
            if lead:
                cluster_flag(1, 0, 0)
                cluster_flag(1, 1, 0)
                cluster_flag(1, 2, 0)
            sync()  # every block started, its flags clear, before any block raises one
        for s in range(steps):
            par = (parity + s) % 2
            if wp.static(cluster == 1):
                pend = rflag[r]
                if pend != 0:
                    sync()  # every thread has read the flag before it is cleared
                    if lane == 0:
                        rflag[r] = 0
            if pend != 0:
                if par == 0:
                    block_rebuild(r, lane, bd, n, x0, group, dims, cell_width, cell_count, cell_members, L, r_list,
                                  nbr, nbr_count, nbr_first, x_build, status)
                else:
                    block_rebuild(r, lane, bd, n, x1, group, dims, cell_width, cell_count, cell_members, L, r_list,
                                  nbr, nbr_count, nbr_first, x_build, status)
            crossed = int(0)
            if par == 0:
                crossed = block_step(r, lane, bd, x0, vh, species, nbr, nbr_count, V0r, a_x, a_y, n, L, pp, half_dt_m,
                                     dt, x_build, trigger2, big, max_step2, x1, image, rflag, status, f_acc)
            else:
                crossed = block_step(r, lane, bd, x1, vh, species, nbr, nbr_count, V0r, a_x, a_y, n, L, pp, half_dt_m,
                                     dt, x_build, trigger2, big, max_step2, x0, image, rflag, status, f_acc)
            if wp.static(cluster > 1):
                slot = s % 3
                b = block_sync_or(crossed)  # every thread of the block calls it (a barrier)
                if b != 0 and lead:
                    cluster_flag(2, slot, wp.static(cluster))  # into every block of the cluster
                if lead:
                    cluster_flag(1, (s + 1) % 3, 0)  # the next step's slot: last read two barriers ago
                sync()
                pend = cluster_flag(0, slot, 0)
            else:
                sync()
        if wp.static(cluster > 1):
            if lane == 0:
                rflag[r] = pend

    # the tile allocator's per-thread table has WP_TILE_BLOCK_DIM entries: the module's default block_dim
    # (256) would be too few for a launch of more threads per block compiled ahead of time
    run_blocks.module.options["block_dim"] = block_dim
    return run_blocks
