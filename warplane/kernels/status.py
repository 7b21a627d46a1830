"""The status array of the kernels: its slots (ST_*) and the error bits of its first slot (ERR_*).

The kernels raise them on the device (atomics and plain stores), the host reads the array once a
block of steps (engine.py, graphs.py, blocks.py) and grows the lists on an overflow (neighbors.py).
"""

import warp as wp

__all__ = ["ERR_NONFINITE", "ERR_FAST", "ST_ERROR", "ST_OVERFLOW", "ST_MAXCOUNT", "ST_CELL_OVERFLOW",
           "ST_CELL_MAXCOUNT", "ST_UNSAFE", "ST_SIZE"]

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
