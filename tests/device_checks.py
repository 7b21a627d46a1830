"""Checks of single warplane device functions, run by the CPU tests and by tests/test_cuda.py alike."""

import numpy as np
import warp as wp

from warplane import kernels


@wp.kernel
def _reciprocals(x: wp.array(dtype=wp.float32), fast: wp.array(dtype=wp.float32), div: wp.array(dtype=wp.float32)):
    i = wp.tid()
    fast[i] = kernels.rcp_f32(x[i])
    div[i] = wp.float32(1.0) / x[i]


def reciprocal_mismatches(device: str) -> str:
    """'' if kernels.rcp_f32 gives, on ``device``, the bits of the device's ``1.0f / x`` and of numpy's
    IEEE division for every x tried, else what differs.  x: 4096 random mantissas of each of the 252
    exponents of its range (2^-126 <= |x| < 2^126), the range's ends, both signs (2 M values)."""
    rng = np.random.default_rng(7)
    exponents = np.arange(1, 253, dtype=np.uint32)                # biased exponents
    mantissas = rng.integers(0, 1 << 23, size=(exponents.size, 4096), dtype=np.uint32)
    ends = np.array([0, (1 << 23) - 1], dtype=np.uint32)
    bits = np.concatenate([((exponents[:, None] << 23) | mantissas).ravel(), (1 << 23) | ends, (252 << 23) | ends])
    bits = np.concatenate([bits, bits | np.uint32(1 << 31)])
    x = bits.view(np.float32)
    xs = wp.array(x, dtype=wp.float32, device=device)
    fast = wp.empty_like(xs)
    div = wp.empty_like(xs)
    wp.launch(_reciprocals, dim=x.size, inputs=[xs, fast, div], device=device)
    expected = (np.float32(1.0) / x).view(np.uint32)
    if not np.array_equal(div.numpy().view(np.uint32), expected):
        return f"{device}'s division is not IEEE's"
    got = fast.numpy().view(np.uint32)
    bad = np.flatnonzero(got != expected)
    if bad.size:
        k = bad[0]
        return f"{bad.size} of {x.size} differ on {device}, e.g. 1/{x[k]!r}: {got[k]:#x} against {expected[k]:#x}"
    return ""
