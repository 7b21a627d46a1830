"""Size limits of a run, checked before anything is allocated or written (no Warp here).

* **Particles.**  Warp indexes an array with signed 32-bit byte offsets (``array_t`` strides are
  ``int``), so no array may hold more than 2^31 - 1 bytes.  The largest arrays of a simulation are
  the Verlet list, ``capacity x N`` int32 entries (capacity: see :func:`list_capacity`, with room for
  one growth step of :meth:`warplane.neighbors.NeighborList.grow`), and, on CUDA, the cell lists,
  ``dims^2 x cell_capacity`` int32 entries.  :func:`check_particle_arrays` refuses a box side ``L``
  whose arrays would not fit and names the largest L that does.
* **Steps.**  ``MAX_STEPS`` = 10^12: at 10^5 steps/s (a small system on a fast GPU) such a run takes
  four months, on a CPU decades; the step counter (int64), the GSD step field (uint64) and the
  simulated time step * dt (float64, exact integers below 2^53 ~ 9e15) all still hold it exactly.
  A larger count is a typo or a "run forever" that no run directory can finish: it is refused.
"""

from __future__ import annotations

import math

__all__ = ["MAX_ARRAY_BYTES", "MAX_STEPS", "list_capacity", "cell_capacity", "array_bytes",
           "check_particle_arrays", "max_box_side", "skin_range"]

#: Largest array Warp can index: byte offsets are signed 32-bit integers.
MAX_ARRAY_BYTES = 2 ** 31 - 1
#: Largest number of steps of one run (see the module docstring).
MAX_STEPS = 10 ** 12
_INT32 = 4


def list_capacity(r_list: float, density: float) -> int:
    """Initial per-particle capacity of the Verlet list (neighbours within r_list at twice the density)."""
    return int(math.ceil(math.pi * r_list ** 2 * max(density, 0.5) * 2.0)) + 8


def cell_capacity(cell_width: float, density: float) -> int:
    """Initial per-cell capacity of the CUDA cell lists."""
    return int(math.ceil(cell_width ** 2 * max(density, 0.5) * 3.0)) + 8


def _grown(capacity: int) -> int:
    return int(capacity * 1.25) + 4


def array_bytes(L: float, density: float, cutoff: float, skin: float, replicas: int = 1) -> int:
    """Bytes of the largest array a simulation of this box allocates (list grown once included)."""
    n = round(density * L * L) * replicas
    r_list = cutoff + skin
    dims = max(3, int(math.floor(L / r_list)))
    width = L / dims
    nbr = _grown(list_capacity(r_list, density)) * n * _INT32
    cells = replicas * dims * dims * _grown(cell_capacity(width, density)) * _INT32
    return max(nbr, cells, 3 * 8 * n)


def max_box_side(density: float, cutoff: float, skin: float, replicas: int = 1) -> float:
    """The largest whole L whose arrays fit Warp's 32-bit indexing."""
    lo, hi = 1.0, 1.0e6
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if array_bytes(mid, density, cutoff, skin, replicas) <= MAX_ARRAY_BYTES:
            lo = mid
        else:
            hi = mid
    return float(math.floor(lo))


def check_particle_arrays(L: float, density: float, cutoff: float, skin: float, replicas: int = 1) -> None:
    """ValueError naming 'L' (and the largest allowed L) if the arrays would exceed Warp's limit;
    a skin that is not a finite number >= 0 is a ValueError naming 'skin'
    (:func:`warplane.validation.check_skin`)."""
    from .validation import check_skin

    check_skin(skin)
    if array_bytes(L, density, cutoff, skin, replicas) <= MAX_ARRAY_BYTES:
        return
    n = round(density * L * L)
    lmax = max_box_side(density, cutoff, skin, replicas)
    batch = f" for a batch of {replicas} replicas (fewer replicas_per_batch allow more)" if replicas > 1 else ""
    raise ValueError(f"parameter 'L' = {L:g} is too large: N = {n} particles{batch} need arrays beyond the "
                     f"2^31-byte limit of Warp's 32-bit array indexing; allowed: L <= {lmax:g} at density "
                     f"{density:g} with skin {skin:g}")


def skin_range(cutoff: float) -> tuple[float, float]:
    """(low, high) of the Verlet-list skin: 0 < skin <= 2 * cutoff (warplane.neighbors.NeighborList)."""
    return 0.0, 2.0 * cutoff
