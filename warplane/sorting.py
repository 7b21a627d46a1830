"""Spatial sorting of particles along a Hilbert curve, and the tag <-> slot map that hides it.

Every ``sort_every`` steps (an :class:`~warplane.engine.Engine` option, 0 = off, the default) the
particles are reordered in memory so that particles near each other in space sit near each other
in the arrays (as HOOMD-blue's SFC sorter does): the neighbour gathers of the force loop then hit
fewer cache lines (GPU) and stay in cache (CPU).

The sort key of slot i is ``replica << 2b | hilbert(cx, cy)``: the replica index r = i // n in the
high bits, so that every replica's particles stay in its index range r*n .. (r+1)*n - 1, and the
Hilbert index of the particle's cell (cells of side ~sigma on a 2^b x 2^b grid covering the box) in
the low bits.  ``wp.utils.radix_sort_pairs`` (stable: particles of one cell keep their relative
order, so the sort is deterministic, and a replica is sorted as it would be alone) gives the
permutation; every per-particle array of the state (x_n, v_{n-1/2}, image, species, tag) is
gathered into the new order, and the neighbour list is rebuilt before the next force evaluation.

``tag[i]`` is the original index of the particle now in slot i (identity until the first sort).
Everything read out goes through the inverse permutation, so users see particles in their original
order: snapshots, forces, species, images, GSD frames and ``state_dict()`` (whose arrays are in the
original order, with ``tag`` and ``sort_every`` beside them so that a restore puts every particle
back in its slot and continues bit for bit; a state without ``tag`` -- written before sorting
existed -- loads with the identity).

No round-off: the force on i is summed over its neighbour row sorted by tag (and on the CPU the
particles run in tag order, each pair evaluated by its particle of the smaller tag,
:mod:`warplane.kernels.neighbors`), so the sums see the same particles in the same order whatever
slots they sit in: a sorted run keeps the unsorted run's trajectory bit for bit, on every device and
step path, for every ``sort_every``.  Only the read-outs that sum over all particles in slot order
(the thermo sums of :mod:`warplane.readout`: kinetic energies, drift, pair energy) may differ in their
last bits.  The kernels read the tags and their inverse (``slot[tag[i]] = i``) from the
:class:`~warplane.device_state.DeviceState` (``state.tag``, ``state.slot``, the identity until the
first sort).
"""

# (no "from __future__ import annotations": Warp reads the kernels' annotations as objects)

import functools
import numbers

import numpy as np
import warp as wp

__all__ = ["ParticleOrder", "check_sort_every", "sort_period", "hilbert_index_host"]


def check_sort_every(sort_every) -> int:
    """``sort_every`` as an int, or ``ValueError`` naming it (an integer >= 0; 0 = never sort)."""
    if isinstance(sort_every, bool) or not isinstance(sort_every, numbers.Integral) or sort_every < 0:
        raise ValueError(f"sort_every must be an integer >= 0 (steps between spatial sorts of the particles; "
                         f"0 = never sort), got {sort_every!r}")
    return int(sort_every)


def sort_period(sort_every: int, block: int | None) -> int:
    """Steps between sorts: ``sort_every``, on CUDA rounded up to whole graph blocks of ``block``
    steps (a sort runs between captured blocks, never inside one)."""
    if block is None:
        return sort_every
    return -(-sort_every // block) * block


def _curve_bits(nc: int) -> int:
    """b with 2^b >= nc."""
    return max(1, int(nc - 1).bit_length())


def hilbert_index_host(cx: int, cy: int, bits: int) -> int:
    """Host twin of the kernel's Hilbert index of cell (cx, cy) on a 2^bits grid (for tests)."""
    n = 1 << bits
    d = 0
    s = n >> 1
    while s > 0:
        rx = 1 if cx & s else 0
        ry = 1 if cy & s else 0
        d += s * s * ((3 * rx) ^ ry)
        if ry == 0:
            if rx == 1:
                cx = n - 1 - cx
                cy = n - 1 - cy
            cx, cy = cy, cx
        s >>= 1
    return d


@functools.cache
def get_sort_kernels(dtype):
    """The key and gather kernels of one precision."""
    vec2 = wp.vec2d if dtype == wp.float64 else wp.vec2f
    pos = vec2  # positions, as in warplane.kernels

    @wp.kernel(module="unique", enable_backward=False)
    def sort_keys(x: wp.array(dtype=pos), n_per_replica: int, inv_w: dtype, nc: int, bits: int,
                  keys: wp.array(dtype=wp.int64), values: wp.array(dtype=int)):
        """keys[i] = replica << 2 bits | Hilbert index of i's cell; values[i] = i."""
        i = wp.tid()
        xi = x[i]
        cx = wp.clamp(int(xi[0] * inv_w), 0, nc - 1)
        cy = wp.clamp(int(xi[1] * inv_w), 0, nc - 1)
        side = int(1) << bits
        d = wp.int64(0)
        s = side >> 1
        while s > 0:
            rx = int(0)
            ry = int(0)
            if (cx & s) != 0:
                rx = 1
            if (cy & s) != 0:
                ry = 1
            d = d + wp.int64(s) * wp.int64(s) * wp.int64((3 * rx) ^ ry)
            if ry == 0:
                if rx == 1:
                    cx = side - 1 - cx
                    cy = side - 1 - cy
                t = cx
                cx = cy
                cy = t
            s = s >> 1
        r = wp.int64(i // n_per_replica)
        keys[i] = (r << wp.int64(2 * bits)) | d
        values[i] = i

    @wp.kernel(module="unique", enable_backward=False)
    def gather(perm: wp.array(dtype=int), x: wp.array(dtype=pos), vh: wp.array(dtype=vec2),
               image: wp.array(dtype=wp.vec2i), species: wp.array(dtype=wp.int8), tag: wp.array(dtype=int),
               x_out: wp.array(dtype=pos), vh_out: wp.array(dtype=vec2), image_out: wp.array(dtype=wp.vec2i),
               species_out: wp.array(dtype=wp.int8), tag_out: wp.array(dtype=int)):
        """Slot i of the new order takes the particle of old slot perm[i]."""
        i = wp.tid()
        j = perm[i]
        x_out[i] = x[j]
        vh_out[i] = vh[j]
        image_out[i] = image[j]
        species_out[i] = species[j]
        tag_out[i] = tag[j]

    @wp.kernel(module="unique", enable_backward=False)
    def invert(tag: wp.array(dtype=int), slot: wp.array(dtype=int)):
        """slot[tag[i]] = i: the slot of each tag."""
        i = wp.tid()
        slot[tag[i]] = i

    return sort_keys, gather, invert


class ParticleOrder:
    """The slot order of an engine's particles: the tag map and the sorter.

    ``state`` is the :class:`~warplane.device_state.DeviceState` whose arrays are reordered (an
    engine holds one ParticleOrder); on CUDA sorts fall on whole graph blocks of ``graph_block``
    steps.  ``tag`` is None while the order is the original one (nothing is permuted on read-out
    then); the device arrays the kernels read are the state's ``tag`` and ``slot``.
    """

    def __init__(self, state, sort_every: int = 0, graph_block: int | None = None):
        self._e = state
        self._block = graph_block
        self.sort_every = check_sort_every(sort_every)
        self._tag_host: np.ndarray | None = None
        self._scratch = None
        self.sorts = 0

    # ---------------------------------------------------------------- schedule
    @property
    def period(self) -> int:
        """Steps between sorts (``sort_every``, rounded up to whole graph blocks on CUDA)."""
        e = self._e
        return sort_period(self.sort_every, None if e.device == "cpu" else self._block)

    def advance(self, steps: int, run) -> None:
        """Run ``steps`` steps through ``run(k)`` in chunks that end at multiples of :attr:`period`
        (absolute steps), sorting before a chunk that starts at such a multiple.  The schedule
        depends on the step count alone, so a restored state sorts where the original run did."""
        e = self._e
        K = self.period
        while steps > 0:
            if K == 0:
                run(steps)
                return
            if e.step % K == 0:
                self.sort()
            k = min(steps, K - e.step % K)
            run(k)
            steps -= k

    # ---------------------------------------------------------------- the sort
    def _buffers(self):
        e = self._e
        if self._scratch is None:
            N = e.N
            dev = e.device
            k = e.k
            self._scratch = dict(
                keys=wp.zeros(2 * N, dtype=wp.int64, device=dev),
                values=wp.zeros(2 * N, dtype=int, device=dev),
                x=wp.zeros(N, dtype=k.pos, device=dev), vh=wp.zeros(N, dtype=k.vec2, device=dev),
                image=wp.zeros(N, dtype=wp.vec2i, device=dev), species=wp.zeros(N, dtype=wp.int8, device=dev),
                tag=wp.zeros(N, dtype=int, device=dev))
        return self._scratch

    @property
    def tag(self) -> wp.array | None:
        """The device tags (``tag[i]``: the original index of the particle in slot i), None while
        they are the identity."""
        return self._e.tag if self._e.by_tag else None

    def sort(self) -> None:
        """Reorder the particles along the Hilbert curve now (per replica) and request a list rebuild."""
        e = self._e
        p = e.params[0]
        dev = e.device
        s = self._buffers()
        sort_keys, gather, invert = get_sort_kernels(e.k.dtype)
        nc = max(1, int(p.L // p.sigma))
        bits = _curve_bits(nc)
        x = e.x[e.parity]
        wp.launch(sort_keys, dim=e.N, inputs=[x, e.n, e.k.dtype(nc / p.L), nc, bits, s["keys"], s["values"]],
                  device=dev)
        end_bit = 2 * bits + max(1, int(e.R - 1).bit_length())
        wp.utils.radix_sort_pairs(s["keys"], s["values"], e.N, 0, min(63, end_bit))
        wp.launch(gather, dim=e.N, inputs=[s["values"], x, e.vh, e.image, e.species, e.tag,
                                            s["x"], s["vh"], s["image"], s["species"], s["tag"]], device=dev)
        # copy back into the same arrays: recorded launches and captured graphs keep their pointers
        wp.copy(x, s["x"])
        wp.copy(e.vh, s["vh"])
        wp.copy(e.image, s["image"])
        wp.copy(e.species, s["species"])
        wp.copy(e.tag, s["tag"])
        wp.launch(invert, dim=e.N, inputs=[e.tag, e.slot], device=dev)
        e.set_by_tag(True)
        self._tag_host = None
        e.rebuild.fill_(1)       # rows hold old slot indices: rebuild before the next force
        self.sorts += 1

    # ---------------------------------------------------------------- read-out and state
    def host_tag(self) -> np.ndarray | None:
        """``tag`` on the host (cached until the next sort), None for the identity."""
        if not self._e.by_tag:
            return None
        if self._tag_host is None:
            self._tag_host = self._e.tag.numpy().copy()
        return self._tag_host

    def to_original(self, a: np.ndarray) -> np.ndarray:
        """A host array over all N slots (first axis) reordered to the original particle order
        (``a`` itself while the order is the identity)."""
        tag = self.host_tag()
        if tag is None:
            return a
        out = np.empty_like(a)
        out[tag] = a
        return out

    def reset(self) -> None:
        """Back to the original order (the arrays were just loaded in that order)."""
        if self._e.by_tag:
            self._set(np.arange(self._e.N, dtype=np.int32))
        self._e.set_by_tag(False)
        self._tag_host = None

    def _set(self, tag: np.ndarray) -> None:
        """The state's tag and slot arrays from host tags (a permutation of 0 .. N-1)."""
        slot = np.empty_like(tag)
        slot[tag] = np.arange(tag.size, dtype=np.int32)
        self._e.tag.assign(tag)
        self._e.slot.assign(slot)

    def state(self, sl: slice) -> dict:
        """The state-dict entries of the slots ``sl`` (one replica or all): ``sort_every``, and
        ``tag`` (relative to the slice's first original index) once the order is not the identity."""
        out = {"sort_every": self.sort_every}
        tag = self.host_tag()
        if tag is not None:
            out["tag"] = (tag[sl] - sl.start).astype(np.int32)
        return out

    def load(self, state: dict, arrays: dict) -> dict:
        """Set the order from ``state`` (its ``tag``, or the identity for a state without one) and
        return ``arrays`` (name -> host array in the original order) permuted into slot order."""
        self.reset()
        if "tag" not in state:
            return arrays
        tag = np.asarray(state["tag"], dtype=np.int32)
        N = self._e.N
        if tag.shape != (N,) or not np.array_equal(np.sort(tag), np.arange(N)):
            raise ValueError("state 'tag' must be a permutation of 0 .. N-1")
        n = self._e.n
        if np.any(tag // n != np.arange(N) // n):
            raise ValueError("state 'tag' moves particles between replicas")
        self._set(tag)
        self._e.set_by_tag(True)
        self._tag_host = tag.copy()
        return {k: np.asarray(v)[tag] for k, v in arrays.items()}
