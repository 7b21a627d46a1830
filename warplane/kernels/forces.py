"""Force laws of the kernels: the pair potentials' ``wp.func`` s, the pair term and the neighbour-row sums.

Pair potential: every pair kernel calls ``energy_force(r2, pp)``, one ``wp.func`` per potential
(:func:`_pair_funcs`: -dphi/dr / r and phi of r^2) chosen when the kernels are generated
(``get_kernels(dtype, potential)``), so the hot loop has no branch on the potential and WCA/LJ run
the same floating-point operations as before the seam existed.  Its parameters travel as one struct,
``PairParams``: the cut-off^2, the energy shift, epsilon, sigma, sigma^2, then one field for each
parameter a row of :data:`warplane.potentials.POTENTIAL_TABLE` names (``PairPotential.parameters``:
Yukawa's ``kappa``), in table order; :func:`pair_params` fills them from a Params.  The host-side twin
(numpy phi, -dphi/dr, default cut-off) is :mod:`warplane.potentials`.

Adding a pair potential with a parameter of its own, say Morse with ``alpha``, touches two places:

1. its row of ``POTENTIAL_TABLE`` in warplane/potentials.py, with ``parameters=("alpha",)``:
   ``PairParams`` then has a field ``alpha`` and :func:`pair_params` sets it to ``p.alpha`` (in the
   run's precision; 0 where a Params has none);
2. its ``wp.func`` in :func:`_pair_funcs` below, reading ``pp.alpha``, and its name in the table
   of functions there::

       def morse_pair(r2: dtype, pp: PairParams):  # phi = eps [e^(-2 alpha (r - s)) - 2 e^(-alpha (r - s))]
           r = wp.sqrt(r2)
           ex = wp.exp(-pp.alpha * (r - pp.sigma))
           e = pp.epsilon * (ex * ex - dtype(2.0) * ex)
           ff = dtype(2.0) * pp.alpha * pp.epsilon * (ex * ex - ex) * rcp(r)
           return ff, e

       funcs = {..., "morse": morse_pair}

A user gives ``alpha`` as ``Params(potential="morse", potential_params={"alpha": 1.5})`` (or the same
table in TOML): Params checks it against the row's ``parameters`` and reads it as ``p.alpha``, with no
edit of warplane/params.py (tests/test_potentials.py adds Morse this way to a copy of the package).

Row sums: :func:`_row_funcs` generates, per precision and pair function, :func:`pair_terms` and the
one neighbour-row loop (``make_row_sum``) in its variants -- the full row (``pair_force``, the CUDA
step and the replica blocks), the full row with the pair energy (``pair_force_energy``: ``finish``
and ``half_step_velocity``) and the CPU's pair-once sum (``pair_force_serial_from``).
"""


import functools
import types

import warp as wp

from ..potentials import POTENTIAL_TABLE, POTENTIALS
from .access import _DIV, _RCP, _VEC2_ACCESS, ldi, ldi2

__all__ = ["PAIR_PARAMETERS", "pair_params"]

#: The fields of ``PairParams`` that every potential gets (cut-off^2, shift, epsilon, sigma, sigma^2).
_COMMON_FIELDS = ("rc2", "shift", "epsilon", "sigma", "sigma2")
#: The potentials' own parameters, from the potential table: one ``PairParams`` field each (0 for the
#: potentials that do not read it), in table order.
PAIR_PARAMETERS = tuple(dict.fromkeys(name for pot in POTENTIAL_TABLE.values() for name in pot.parameters))


@functools.cache
def _types(dtype):
    """Vector types, the pair-potential parameter struct and the helpers of one precision."""
    vec3 = wp.vec3d if dtype == wp.float64 else wp.vec3f
    vec2 = wp.vec2d if dtype == wp.float64 else wp.vec2f

    # rc2: squared cut-off radius; shift: -phi(r_c), added to the pair energy (not to the force); then
    # epsilon, sigma, sigma^2 and the potentials' own parameters (PAIR_PARAMETERS)
    fields = {name: dtype for name in _COMMON_FIELDS + PAIR_PARAMETERS}
    PairParams = wp.struct(type("PairParams", (), {
        "__annotations__": fields, "__module__": __name__, "__qualname__": "_types.<locals>.PairParams",
        "__doc__": """Parameters of the pair potential (absolute units, cast to the run's precision).  Every
        potential reads the fields it needs; a potential's own parameter is a field from its row of the
        potential table (:data:`PAIR_PARAMETERS`), filled by :func:`pair_params`."""}))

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
    epsilon, energy shift, and each parameter of :data:`PAIR_PARAMETERS`, 0 where ``p`` has none)."""
    d = k.dtype
    s = k.PairParams()
    s.rc2 = d(p.cutoff ** 2)
    s.shift = d(p.energy_shift)
    s.epsilon = d(p.epsilon)
    s.sigma = d(p.sigma)
    s.sigma2 = d(p.sigma ** 2)
    for name in PAIR_PARAMETERS:
        setattr(s, name, d(getattr(p, name, None) or 0.0))
    return s


@functools.cache
def _pair_funcs(dtype, fast_rcp: bool = False):
    """One ``wp.func`` per pair potential: (r^2, PairParams) -> (-dphi/dr / r, phi(r) unshifted).
    The host-side twin of each (numpy phi and -dphi/dr, default cut-off) is in
    :mod:`warplane.potentials`; tests/test_potentials.py checks that the two agree.

    ``fast_rcp``: the reciprocals through :func:`rcp_f32` (float32; the same bits as the division in
    its range) instead of the division -- for the replica-block kernel, where it pays; the graph path's
    ``step`` kernel keeps the division, measured faster there (docs/performance.md)."""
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


@functools.cache
def _row_funcs(dtype, energy_force):
    """The pair term and the neighbour-row sums of one precision and pair function ``energy_force``
    (one of :func:`_pair_funcs`): a namespace of ``pair_terms``, ``pair_force``, ``pair_force_energy``
    and ``pair_force_serial_from``."""
    vec3, vec2, PairParams, min_image = _types(dtype)
    load2, store2 = _VEC2_ACCESS[dtype]
    pos = vec2  # positions (x, y) in [0, L)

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
        * ``pair_force_serial_from`` (serial = True): when particles run one after another in tag
          order (:func:`step_serial`, the CPU) each pair is evaluated once, by its particle of the
          smaller tag, which adds it to its own force and subtracts it from f_acc[j] of the later
          particle j.  When particle i runs, every pair with a particle of a smaller tag is already
          in f_acc[i], so the force on i is complete; f_acc is zero before and after the launch.
          Rows are sorted by tag, so the larger-tag entries are the row's tail, from position
          ``first`` on (the builders store it per particle in ``nbr_first``).  The other variants
          ignore ``first``.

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
                # register; faster than four here, whose masked slots are mostly idle in a j > i tail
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

    return types.SimpleNamespace(pair_terms=pair_terms, pair_force=pair_force, pair_force_energy=pair_force_energy,
                                 pair_force_serial_from=pair_force_serial_from)
