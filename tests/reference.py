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
