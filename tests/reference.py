"""Independent references shared by the CPU and CUDA tests: the O(N^2) numpy force/energy sum and
small configuration builders (no warplane kernels involved)."""

import numpy as np

import warplane as wl
from warplane.params import LJ_CUTOFF, WCA_CUTOFF



def reference_forces(pos, L, potential="wca", eps=1.0, sigma=1.0):
    """All-pairs minimum-image forces and total energy, numpy, float64."""
    rc = (WCA_CUTOFF if potential == "wca" else LJ_CUTOFF) * sigma
    sr6c = (sigma / rc) ** 6
    shift = -4 * eps * (sr6c ** 2 - sr6c)
    d = pos[:, None, :] - pos[None, :, :]
    d -= L * np.round(d / L)
    r2 = np.sum(d * d, axis=-1)
    np.fill_diagonal(r2, np.inf)
    inside = r2 < rc * rc
    s6 = np.where(inside, (sigma ** 2 / r2) ** 3, 0.0)
    ff = np.where(inside, 24 * eps * s6 * (2 * s6 - 1) / r2, 0.0)
    f = np.sum(ff[:, :, None] * d, axis=1)
    e = np.where(inside, 4 * eps * s6 * (s6 - 1) + shift, 0.0)
    return f, 0.5 * e.sum()


def snapshot_of(pos, L, vel=None, species=None):
    n = len(pos)
    if species is None:
        species = np.tile([1, -1], n // 2)
    if vel is None:
        vel = np.zeros((n, 2))
    return wl.Snapshot(pos, vel, species, L)


def random_gas(n, L, rng, rmin=0.85, fixed=()):
    """``fixed`` points plus a randomly jittered square lattice (no pair closer than ~rmin)."""
    fixed = np.asarray(fixed, float).reshape(-1, 2)
    side = int(np.floor(L / (rmin + 0.2)))
    a = L / side
    g = (np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2) + 0.5) * a
    g += rng.uniform(-(a - rmin) / 2, (a - rmin) / 2, g.shape)
    d = g[:, None, :] - fixed[None, :, :]
    d -= L * np.round(d / L)
    keep = np.all(np.sum(d * d, -1) > rmin ** 2, axis=1) if len(fixed) else np.ones(len(g), bool)
    g = rng.permutation(g[keep])[: n - len(fixed)]
    assert len(g) == n - len(fixed)
    return np.concatenate([fixed, g])


def frame_errors(read_back, rendered):
    """Mean absolute pixel difference of every frame read back from a movie against every rendered
    frame: (n_read, n_rendered) float array."""
    a = np.asarray(read_back, dtype=np.int16)
    b = np.asarray(rendered, dtype=np.int16)
    assert a.shape[1:] == b.shape[1:], (a.shape, b.shape)
    return np.array([[np.mean(np.abs(x - y)) for y in b] for x in a])


def assert_frames_are_their_renders(read_back, rendered, codec_max=12.0):
    """Each frame read back is its own render: within ``codec_max`` of it (lossy H.264 at crf 23 and
    GIF's 256-colour palette measure 3.5-5.9 on these frames; a wrong frame ~30), and nearer to it
    than to any other frame's render (so a frame shifted or repeated is caught even where two
    renders are alike)."""
    assert len(read_back) == len(rendered), (len(read_back), len(rendered))
    err = frame_errors(read_back, rendered)
    own = np.diag(err)
    assert np.all(own < codec_max), own
    for i in range(len(own)):
        others = np.delete(err[i], i)
        assert np.all(own[i] < others), (i, own[i], others)
    return err


def simple_order_parameter(snap, n_strips):
    """Eq. def-phi, independent numpy version: strips of width L/n_strips parallel to x."""
    strip = np.minimum((snap.positions[:, 1] / (snap.L / n_strips)).astype(int), n_strips - 1)
    plus = np.bincount(strip[snap.species == 1], minlength=n_strips)
    minus = np.bincount(strip[snap.species == -1], minlength=n_strips)
    tot = plus + minus
    ok = tot > 0
    return np.mean(np.abs(plus - minus)[ok] / tot[ok])


def largest_neighbour_count(positions, L, radius):
    """The largest number of other particles within ``radius`` of one particle (minimum image), O(N^2)."""
    d = positions[:, None, :] - positions[None, :, :]
    d -= L * np.round(d / L)
    r2 = np.sum(d * d, -1)
    np.fill_diagonal(r2, np.inf)
    return int(np.max(np.sum(r2 < radius ** 2, axis=1)))
