"""How an engine steps: a :class:`Plan` (path, block size, cluster, steps a launch, spatial sort), chosen once.

Three step paths give the same trajectory, bit for bit; only their speed differs:

* ``"host"``: the CPU's loop, one recorded launch a step (the only path on the CPU);
* ``"graph"``: CUDA graphs of ``graph_block`` steps, the neighbour-list rebuild test inside the
  graph (:mod:`warplane.steppers.graphs`);
* ``"blocks"``: one CUDA thread block, or a cluster of blocks, a replica, ``launch_steps`` steps a
  launch (:mod:`warplane.steppers.blocks`).

``step_path="auto"`` resolves through :func:`plan_for` from the particles per replica, the number
of replicas and the device.  The replica blocks win while a replica is small enough for the blocks
given to it: a replica gets a cluster of up to 16 blocks (:func:`cluster_size`), so few large
replicas use a small part of the GPU, where the graph path uses all of it.  The thresholds
(:data:`BLOCKS_UP_TO`) are measured from a flowing state with ``benchmarks/bench_plan.py`` (the table
"How the step path is chosen" in docs/performance.md).  The graph path sorts the particles along a
Hilbert curve every :data:`SORT_EVERY` steps for replicas of at least :data:`SORT_FROM` particles
(measured the same way: a flowing state scrambles the slots, and the neighbour gathers then miss the
caches); the sort changes no trajectory (:mod:`warplane.sorting`).  A user can pass a :class:`Plan` instead
(``step_path=plan_for(...).replace(...)``, or ``Plan(...)``); an engine keeps it as ``engine.plan``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

__all__ = ["BLOCKS_UP_TO", "GRAPH_BLOCK", "SORT_EVERY", "SORT_FROM", "LAUNCH_STEPS", "MAX_BLOCK_DIM", "MAX_CLUSTER", "MAX_NONPORTABLE_CLUSTER",
           "NONPORTABLE_REPLICAS", "PATHS", "STEP_PATHS", "Plan", "block_registers", "block_size",
           "cluster_size", "plan_for"]

#: What ``step_path`` accepts besides a :class:`Plan`.
STEP_PATHS = ("auto", "graph", "blocks")
#: The paths a :class:`Plan` can hold.
PATHS = ("host", "graph", "blocks")
#: Steps a captured CUDA graph by default (``graph_block`` of Engine, Simulation and Ensemble).
GRAPH_BLOCK = 200
#: Steps a replica-block launch where ``graph_block`` is not given: the status is read, and a chunk
#: that went bad replayed a step at a time, once a launch; each launch costs host work while the GPU
#: waits, so launches are long (docs/performance.md, levers).
LAUNCH_STEPS = 5000
#: Most threads a block on CUDA.
MAX_BLOCK_DIM = 1024
#: Largest portable thread-block cluster (sm_90).
MAX_CLUSTER = 8
#: Largest cluster at all: a non-portable size of sm_90 (H100 and H200 launch it), taken for at most
#: NONPORTABLE_REPLICAS replicas where the device launches it (else MAX_CLUSTER).
MAX_NONPORTABLE_CLUSTER = 16
NONPORTABLE_REPLICAS = 4
#: ``"auto"`` takes the replica blocks for replicas of at most BLOCKS_UP_TO[c] particles, c the
#: blocks a replica (:func:`cluster_size`), the graphs for larger ones.  Measured on an H100 from a
#: flowing state (benchmarks/bench_plan.py; docs/performance.md): the crossovers lie between the
#: sizes timed (16 blocks: 6,400 / 25,600; 8: 25,600 / 102,400; 2: above 102,400), and each
#: threshold is the geometric middle of its pair, or the largest size timed.
BLOCKS_UP_TO = {16: 12_800, 8: 51_200, 4: 102_400, 2: 102_400, 1: 102_400}
#: The graph path sorts replicas of at least SORT_FROM particles every SORT_EVERY steps (measured from
#: a flowing state with benchmarks/bench_plan.py --sort; docs/performance.md, the levers).
SORT_EVERY = 1000
SORT_FROM = 102_400


@dataclass(frozen=True)
class Plan:
    """How an engine steps (see the module docstring); frozen, ``replace`` gives a variant.

    Parameters
    ----------
    path : str
        "host" (CPU), "graph" or "blocks".
    graph_block : int
        Steps a captured CUDA graph (a whole number of the graphs' rebuild-test periods); also what
        a state dict records.
    launch_steps : int
        Steps a replica-block launch ("blocks"); the graph path's chunk is ``graph_block``.
    block_dim, cluster : int
        Threads a block and blocks a replica ("blocks"; 0 and 1 elsewhere).  On the CPU the block
        path runs one thread a replica (for tests), whatever these say.
    registers : int
        The block kernel's register budget (0: the compiler's choice).
    sort_every : int
        Steps between spatial sorts of the particles (0: never; :mod:`warplane.sorting`); an
        engine's ``sort_every`` argument overrides it.  It changes the speed, never the trajectory.
    """

    path: str
    graph_block: int = GRAPH_BLOCK
    launch_steps: int = LAUNCH_STEPS
    block_dim: int = 0
    cluster: int = 1
    registers: int = 0
    sort_every: int = 0

    def __post_init__(self):
        if self.path not in PATHS:
            raise ValueError(f"Plan.path must be one of {PATHS}, got {self.path!r}")
        for name, low in (("graph_block", 2), ("launch_steps", 1), ("block_dim", 0), ("cluster", 1),
                          ("registers", 0), ("sort_every", 0)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise ValueError(f"Plan.{name} must be a whole number >= {low}, got {v!r}")
        if self.block_dim > MAX_BLOCK_DIM or self.block_dim % 32:
            raise ValueError(f"Plan.block_dim must be a multiple of 32 in [32, {MAX_BLOCK_DIM}] (0: not the "
                             f"block path), got {self.block_dim}")
        if self.cluster > MAX_NONPORTABLE_CLUSTER or self.cluster & (self.cluster - 1):
            raise ValueError(f"Plan.cluster must be a power of two <= {MAX_NONPORTABLE_CLUSTER}, got {self.cluster}")

    def replace(self, **changes) -> "Plan":
        """A copy with ``changes`` (validated)."""
        return dataclasses.replace(self, **changes)


def block_size(n: int, cluster: int, max_dim: int = MAX_BLOCK_DIM) -> int:
    """Threads a block for replicas of ``n`` particles on ``cluster`` blocks: each thread steps particles
    lane, lane + bd, ... (bd = threads a replica), so a replica takes rounds = ceil(n / (cluster max_dim))
    rounds; the block is then made just large enough for that many rounds (a multiple of 32, the
    warp), so that no round runs on a few warps while the rest of the replica waits at the step's
    barrier."""
    rounds = -(-n // (cluster * max_dim))
    per_block = -(-n // (cluster * rounds))
    return min(max_dim, 32 * -(-per_block // 32))


def cluster_size(replicas: int, sm_count: int, arch: int, nonportable: bool = True) -> int:
    """Blocks a replica: the largest power of two <= MAX_CLUSTER with replicas x blocks <= the
    multiprocessors (so that few replicas still fill the GPU), 1 below sm_90 (no clusters); for at most
    NONPORTABLE_REPLICAS replicas MAX_NONPORTABLE_CLUSTER where they fit and ``nonportable`` (the
    device can launch such clusters)."""
    if arch < 90:
        return 1
    top = MAX_NONPORTABLE_CLUSTER if nonportable and replicas <= NONPORTABLE_REPLICAS else MAX_CLUSTER
    c = 1
    while 2 * c <= top and replicas * 2 * c <= sm_count:
        c *= 2
    return c


def block_registers(blocks: int, sm_count: int, block_dim: int) -> int:
    """The block kernel's register budget for a launch of ``blocks`` thread blocks of ``block_dim``
    threads on ``sm_count`` multiprocessors: min(64, 65536 / block_dim) (rounded down to a multiple
    of 8) where the launch puts at most one block on a multiprocessor, min(64, 65536 / (2 block_dim))
    where it has more (two blocks a multiprocessor)."""
    if blocks <= 0 or sm_count <= 0:
        return 0
    return min(64, 8 * (65536 // (block_dim if blocks <= sm_count else 2 * block_dim) // 8))


def _graph_block(graph_block: int | None, check_every: int) -> int:
    """``graph_block`` (default GRAPH_BLOCK) rounded up to whole rebuild-test periods."""
    return -(-(graph_block or GRAPH_BLOCK) // check_every) * check_every


def block_plan(n: int, replicas: int, sm_count: int, arch: int, nonportable: bool = True, **fields) -> Plan:
    """The replica-block plan for ``replicas`` of ``n`` particles on a device of ``sm_count``
    multiprocessors of compute capability ``arch`` (x 10)."""
    c = cluster_size(replicas, sm_count, arch, nonportable)
    bd = block_size(n, c)
    return Plan("blocks", block_dim=bd, cluster=c, registers=block_registers(replicas * c, sm_count, bd), **fields)


def plan_for(n: int, replicas: int = 1, device: str = "cpu", precision: str | None = None, *,
             step_path: str = "auto", builder: str = "cells", graph_block: int | None = None,
             sm_count: int | None = None, arch: int | None = None, check_every: int = 4) -> Plan:
    """The plan for ``replicas`` replicas of ``n`` particles on ``device``.

    Parameters
    ----------
    n, replicas : int
        Particles per replica and replicas.
    device : str
        "cpu" (the host loop) or a CUDA device.
    precision : str, optional
        "float32" or "float64" (the thresholds were measured in float32, the CUDA default, and
        serve both).
    step_path : str
        "auto" (the measured choice), "graph" or "blocks" (that path, sized as "auto" would).
    builder : str
        The neighbour builder: the replica blocks need "cells" ("auto" takes the graphs otherwise).
    graph_block : int, optional
        Steps a captured graph, and, where given, a replica-block launch (default GRAPH_BLOCK and
        LAUNCH_STEPS).
    sm_count, arch : int, optional
        The CUDA device's multiprocessors and compute capability (x 10), read from Warp where not
        given (so that a plan can be made, and tested, without the device).
    check_every : int
        The graphs' rebuild-test period, a divisor of graph_block.
    """
    if step_path not in STEP_PATHS:
        raise ValueError(f"step_path must be one of {STEP_PATHS} or a warplane.plan.Plan, got {step_path!r}")
    if step_path == "blocks" and builder != "cells":
        raise ValueError(f"step_path = 'blocks' needs neighbor_builder = 'cells' (the default), got {builder!r}")
    gb = _graph_block(graph_block, check_every)
    chunk = dict(graph_block=gb, launch_steps=gb if graph_block is not None else LAUNCH_STEPS)
    cpu = str(device) == "cpu"
    if cpu:
        return Plan("blocks", **chunk) if step_path == "blocks" else Plan("host", **chunk)
    if sm_count is None or arch is None:
        import warp as wp  # noqa: PLC0415 (a plan for given device figures needs no Warp)

        d = wp.get_device(device)
        sm_count = d.sm_count if sm_count is None else sm_count
        arch = d.arch if arch is None else arch
    blocks = block_plan(n, replicas, sm_count, arch, **chunk)
    if step_path == "blocks":
        return blocks
    if step_path == "graph" or builder != "cells":
        return Plan("graph", sort_every=SORT_EVERY if n >= SORT_FROM else 0, **chunk)
    if n <= BLOCKS_UP_TO.get(blocks.cluster, 0):
        return blocks
    return Plan("graph", sort_every=SORT_EVERY if n >= SORT_FROM else 0, **chunk)
