"""Reductions of the kernels (per replica, float64 accumulators) and the replicas' rebuild flags.

* :func:`sum_kinetic`: the per-replica thermo sums (:data:`THERMO_COLUMNS`), read by
  :mod:`warplane.readout`;
* :func:`strip_counts`, :func:`strip_order`: the strip order parameter of paper eq. (def-phi);
* :func:`clear_rebuild`, :func:`spread_rebuild`, :func:`gather_rebuild`: the rebuild request
  (one-element array, the condition of a conditional CUDA-graph node) cleared, spread into the
  replicas' own flags before a replica-block launch and gathered back after it.
"""


import functools
import types

import warp as wp

from .forces import _types

__all__ = ["THERMO_COLUMNS", "TH_SUM_U2", "TH_SUM_V2", "TH_SUM_SU", "TH_SUM_U", "TH_SUM_V", "TH_PAIR_ENERGY",
           "clear_rebuild", "strip_order", "spread_rebuild", "gather_rebuild"]

#: Columns of the per-replica thermo sums of :func:`sum_kinetic` (float64, one row per replica):
#: sum u^2, sum v^2, sum s u, sum u, sum v, total pair energy.
THERMO_COLUMNS = ("sum_u2", "sum_v2", "sum_su", "sum_u", "sum_v", "pair_energy")
TH_SUM_U2 = wp.constant(0)
TH_SUM_V2 = wp.constant(1)
TH_SUM_SU = wp.constant(2)
TH_SUM_U = wp.constant(3)
TH_SUM_V = wp.constant(4)
TH_PAIR_ENERGY = wp.constant(5)


@wp.kernel(module="unique", enable_backward=False)
def clear_rebuild(rebuild: wp.array(dtype=int)):
    """rebuild[0] = 0: no rebuild requested."""
    rebuild[0] = 0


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


@functools.cache
def _reduction_kernels(dtype):
    """The reductions of one precision: a namespace of the kernels ``sum_kinetic`` and ``strip_counts``."""
    vec3, vec2, PairParams, min_image = _types(dtype)
    pos = vec2  # positions (x, y) in [0, L)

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

    return types.SimpleNamespace(sum_kinetic=sum_kinetic, strip_counts=strip_counts)
