"""Warp kernels of warplane: pair force, friction + drive, the velocity-Verlet halves, list builds, reductions.

The kernels hold no policy (when to rebuild, what to record): see ``warplane/neighbors.py`` and
``warplane/engine.py``.  One set of kernels is generated per floating-point precision (float32 or
float64) and pair potential by :func:`get_kernels`; every kernel works on a batch of R independent
replicas of n particles each (particle i belongs to replica i // n), so a single system is the case
R = 1.

Positions are vec2 (x, y): 8 (float32) or 16 (float64) bytes a particle instead of the 12 or 24 of
a vec3 with z = 0, so a cache line holds more neighbours; the scattered gathers read them with one
vector load on CUDA (:func:`load2_f32`).  The ``hashgrid`` builder lifts them into a vec3 copy
for ``wp.HashGrid`` (``lift_positions``); checkpoints keep their (N, 3) ``x`` with z = 0.

The modules, by job (each imports only those before it in this list):

* :mod:`.status`: the slots of the status array (ST_*) and its error bits (ERR_*);
* :mod:`.access`: the native load / store accessors and the reciprocals;
* :mod:`.forces`: ``PairParams`` and :func:`pair_params`, the pair potentials' ``wp.func`` s, the pair
  term and the neighbour-row sums (how to add a potential: its docstring);
* :mod:`.integrate`: the velocity-Verlet halves with the trapezoidal friction and the step kernels;
* :mod:`.neighbors`: the Verlet list builders (the kernel side of :mod:`warplane.neighbors`);
* :mod:`.reductions`: the thermo sums, the strip order parameter, the rebuild flags;
* :mod:`.blocks`: the replica-block kernel (:func:`get_block_kernel`).

Kernels and functions that do not depend on the precision are defined at module level; the others
come from a ``functools.cache`` d factory per precision (and pair function) in their module, which
:func:`get_kernels` gathers into one namespace.
"""


import functools
import types

from .access import (_DIV, _RCP, _VEC2_ACCESS, div_f32, ldi, ldi2, ldi8, load2_f32, load2_f64, rcp_f32, rcp_f64,
                     sti, sti2, store2_f32, store2_f64)
from .blocks import _block_kernel, block_sync, block_sync_or, cluster_flag, cluster_sync, get_block_kernel
from .forces import PAIR_PARAMETERS, _pair_funcs, _row_funcs, _types, pair_params
from .integrate import _integrate_funcs, _step_kernels
from .neighbors import _neighbor_funcs, sort_by_tag, sort_row, wrap_cell
from .reductions import (TH_PAIR_ENERGY, TH_SUM_SU, TH_SUM_U, TH_SUM_U2, TH_SUM_V, TH_SUM_V2, THERMO_COLUMNS,
                         _reduction_kernels, clear_rebuild, gather_rebuild, spread_rebuild, strip_order)
from .status import (ERR_FAST, ERR_NONFINITE, ST_CELL_MAXCOUNT, ST_CELL_OVERFLOW, ST_ERROR, ST_MAXCOUNT, ST_OVERFLOW,
                     ST_SIZE, ST_UNSAFE)

__all__ = ["get_kernels", "get_block_kernel", "pair_params", "PAIR_PARAMETERS", "THERMO_COLUMNS",
           "ERR_NONFINITE", "ERR_FAST", "ST_ERROR", "ST_OVERFLOW", "ST_MAXCOUNT", "ST_CELL_OVERFLOW",
           "ST_CELL_MAXCOUNT", "ST_UNSAFE", "ST_SIZE", "TH_SUM_U2", "TH_SUM_V2", "TH_SUM_SU", "TH_SUM_U", "TH_SUM_V",
           "TH_PAIR_ENERGY", "load2_f32", "load2_f64", "store2_f32", "store2_f64", "ldi", "ldi2", "ldi8", "sti",
           "sti2", "rcp_f32", "rcp_f64", "div_f32", "sort_by_tag", "sort_row", "wrap_cell", "block_sync",
           "cluster_sync", "block_sync_or", "cluster_flag", "clear_rebuild", "strip_order", "spread_rebuild",
           "gather_rebuild"]

#: The kernels of one precision that :func:`get_kernels` gathers, by the factory that makes them.
_STEP_KERNELS = ("step", "step_serial", "step_serial_by_tag", "finish", "half_step_velocity")
_LIST_KERNELS = ("lift_positions", "build_list", "bin_particles", "build_list_cells", "build_cells_serial")
_REDUCTION_KERNELS = ("sum_kinetic", "strip_counts")
#: The list kernels that read the particles' tags (their ``by_tag`` twins in ``kernels.by_tag``).
_TAGGED_LIST_KERNELS = ("build_list", "build_list_cells", "build_cells_serial")


class _Kernels:
    """Namespace of kernels for one precision (and one pair potential)."""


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
    the same) is the one :func:`get_block_kernel` builds the replica-block kernel with.

    Attributes: the kernels ``step``, ``step_serial``, ``finish``, ``half_step_velocity`` (of
    :mod:`.integrate`), ``lift_positions``, ``build_list``, ``bin_particles``, ``build_list_cells``,
    ``build_cells_serial`` (:mod:`.neighbors`), ``sum_kinetic``, ``strip_counts``, ``strip_order``,
    ``clear_rebuild``, ``spread_rebuild``, ``gather_rebuild`` (:mod:`.reductions`); the types
    ``dtype``, ``vec3``, ``vec2``, ``pos`` (positions, vec2), ``PairParams``; ``thermo_columns``;
    ``energy_force``, ``block_energy_force`` and ``funcs``, the functions that :func:`get_block_kernel`
    composes into its kernel (and the probes in benchmarks/probe)."""
    vec3, vec2, PairParams, _ = _types(dtype)
    ns = _Kernels()
    ns.dtype, ns.vec3, ns.vec2, ns.pos, ns.PairParams = dtype, vec3, vec2, vec2, PairParams
    ns.thermo_columns = THERMO_COLUMNS
    rows, kick, lists = _row_funcs(dtype, energy_force), _integrate_funcs(dtype), _neighbor_funcs(dtype)
    for factory, names in ((_step_kernels(dtype, energy_force), _STEP_KERNELS), (lists, _LIST_KERNELS),
                           (_reduction_kernels(dtype), _REDUCTION_KERNELS)):
        for name in names:
            setattr(ns, name, getattr(factory, name))
    # the builders whose rows are sorted by tag (an engine whose particles were sorted, warplane.sorting)
    tagged = _neighbor_funcs(dtype, True)
    ns.by_tag = types.SimpleNamespace(**{name: getattr(tagged, name) for name in _TAGGED_LIST_KERNELS})
    ns.clear_rebuild, ns.strip_order = clear_rebuild, strip_order
    ns.spread_rebuild, ns.gather_rebuild = spread_rebuild, gather_rebuild
    ns.energy_force = energy_force
    ns.block_energy_force = block_energy_force or energy_force
    ns.funcs = dict(pair_force=rows.pair_force, pair_force_serial_from=rows.pair_force_serial_from,
                    integrate=kick.integrate, bin_one=lists.bin_one, pair_terms=rows.pair_terms,
                    row_from_cells=lists.row_from_cells)
    return ns
