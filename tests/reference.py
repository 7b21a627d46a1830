"""Independent references shared by the CPU and CUDA tests: the O(N^2) numpy force/energy sum and
small configuration builders (no warplane kernels involved)."""

from types import SimpleNamespace

import numpy as np

import warplane as wl
from warplane.potentials import POTENTIAL_TABLE


# ---- the reference's own pair forms, written here independently of warplane (kernels and table):
#      (r^2, p) -> (-dphi/dr / r, phi(r) unshifted), numpy, float64
def _lj_form(r2, p):
    s6 = (p.sigma ** 2 / r2) ** 3
    return 24 * p.epsilon * s6 * (2 * s6 - 1) / r2, 4 * p.epsilon * s6 * (s6 - 1)


def _yukawa_form(r2, p):
    r = np.sqrt(r2)
    phi = p.epsilon * p.sigma / r * np.exp(-p.kappa * (r - p.sigma))
    return phi * (1 / r + p.kappa) / r, phi


#: The force law of each potential of warplane.potentials.POTENTIAL_TABLE.  The cut-off (the
#: table's default, or Params.cutoff) and the rule "shifted so that phi(r_c) = 0" come from the
#: table; a new potential needs its table entry and, here, its independent form.
PAIR_FORMS = {"wca": _lj_form, "lj": _lj_form, "yukawa": _yukawa_form}


def reference_pairs(pos, L, potential="wca", eps=1.0, sigma=1.0, kappa=None, cutoff=None):
    """All-pairs minimum-image forces (N, 2) and per-particle energies (N,) (half of each pair's
    shifted phi), numpy, float64.  ``cutoff`` None: the table's default cut-off of ``potential``."""
    pot = POTENTIAL_TABLE[potential]
    rc = pot.default_cutoff * sigma if cutoff is None else cutoff
    p = SimpleNamespace(sigma=sigma, epsilon=eps, kappa=kappa, cutoff=rc)
    form = PAIR_FORMS[potential]
    shift = -form(np.float64(rc * rc), p)[1]          # phi(r_c) = 0
    d = pos[:, None, :] - pos[None, :, :]
    d -= L * np.round(d / L)
    r2 = np.sum(d * d, axis=-1)
    np.fill_diagonal(r2, np.inf)
    inside = r2 < rc * rc
    ff, phi = form(np.where(inside, r2, rc * rc), p)
    f = np.sum(np.where(inside, ff, 0.0)[:, :, None] * d, axis=1)
    e_i = 0.5 * np.sum(np.where(inside, phi + shift, 0.0), axis=1)
    return f, e_i


def reference_forces(pos, L, potential="wca", eps=1.0, sigma=1.0, kappa=None, cutoff=None):
    """All-pairs minimum-image forces and total energy, numpy, float64 (see :func:`reference_pairs`)."""
    f, e_i = reference_pairs(pos, L, potential, eps, sigma, kappa, cutoff)
    return f, e_i.sum()


def cutoff_of(potential, sigma=1.0):
    """The default cut-off of a potential, from warplane.potentials' table."""
    return POTENTIAL_TABLE[potential].default_cutoff * sigma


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


def fast_lanes(p, seed=1, device="cpu"):
    """A lanes state of ``p``'s box at its drive: the paper's lattice (species in four bands along y,
    L/2 wide each: two lanes of each species), u = s V0 + N(0, 1.5), v = N(0, 1).  At V0 = 20 its
    fastest particles move 0.023-0.024 sigma a step over the first 300 steps (then the interfaces,
    one lattice spacing apart, roughen and collisions throw particles faster).  ``device``: where the
    lattice is made (``p.init_steps`` = 0: no step runs; a GPU machine may have no CPU compiler)."""
    lattice = wl.Simulation(p, seed=0, device=device).snapshot()
    rng = np.random.default_rng(seed)
    species = np.where(lattice.positions[:, 1] % (p.L / 2) < p.L / 4, 1, -1).astype(np.int8)
    vel = np.column_stack([species * p.V0 + rng.normal(0.0, 1.5, len(species)),
                           rng.normal(0.0, 1.0, len(species))])
    return wl.Snapshot(lattice.positions, vel, species, p.L)
