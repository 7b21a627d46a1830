"""Native load / store accessors and reciprocals of the kernels (``wp.func_native``, one per element type).

* :func:`load2_f32`, :func:`store2_f32` (and the float64 twins): a vec2 element (positions,
  velocities) as one vector access on CUDA; ``_VEC2_ACCESS`` maps a precision to its pair.
* :func:`ldi`, :func:`ldi2`, :func:`sti`, :func:`sti2`, :func:`ldi8`: int32 (and int8) elements of
  neighbour rows, cell lists, counts and species at a 32-bit byte offset.
* :func:`rcp_f32` (CUDA's IEEE reciprocal without its slow-path test), :func:`rcp_f64`,
  :func:`div_f32`: 1/x for the pair potentials; ``_RCP`` (the replica blocks') and ``_DIV`` (the
  other kernels') map a precision to its reciprocal.

Each returns what ``a[i]`` (or ``1 / x``) would, bit for bit, for indices in range; the comments
below say why each exists and where it is used.
"""

import warp as wp

__all__ = ["load2_f32", "load2_f64", "store2_f32", "store2_f64", "ldi", "ldi2", "ldi8", "sti", "sti2",
           "rcp_f32", "rcp_f64", "div_f32"]


# vec2 elements (positions, velocities) as ONE vector load or store on CUDA (ld/st.global.v2.f32,
# .v2.f64): Warp's vector types are aligned to their element, so ``a[i]`` of a vec2 array compiles to
# two scalar accesses.  An element of a Warp allocation sits at i * stride from its 256-byte aligned
# start, a multiple of 8 (16 for float64), so the vector access is aligned (the engine's arrays are
# whole allocations, never offset views).  The byte offset is an unsigned 32-bit product (see
# ``_LDI32`` below: every array of a run is smaller than 2^31 bytes).  The same values as ``a[i]``, bit
# for bit; on the CPU the same offset and two scalar accesses (instead of ``a[i]``, whose wp::index also
# wraps negative indices: dropping it, with the int32 accessors below, made the CPU step faster,
# docs/performance.md).  Used in the step's hot path: the scattered gathers of the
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
