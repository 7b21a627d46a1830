"""Pair potentials: the host-side table, one entry per potential (numpy; no Warp here).

Every potential is a radial pair energy phi(r), used for r < r_c and shifted so that phi(r_c) = 0:

    phi_used(r) = phi(r) - phi(r_c)   (r < r_c),   0 otherwise.

A table entry (:class:`PairPotential`) gives phi(r) and the force magnitude -dphi/dr as numpy
functions of r and the run's :class:`warplane.Params`, the default cut-off in units of sigma, and the
Params fields it reads besides ``sigma``, ``epsilon`` and ``cutoff``.  The same entry serves
``Params`` (default cut-off, energy shift, validation), :func:`warplane.analysis.pair_potential_energy`
and the tests' O(N^2) references.  The device side is one ``wp.func`` per potential in
:mod:`warplane.kernels.forces` (``_pair_funcs``), returning (-dphi/dr / r, phi) of r^2; the kernels
are generated per potential, so the hot loop has no branch on the potential.

Adding a potential: an entry here and a ``wp.func`` in ``kernels.forces._pair_funcs`` (a test checks
that both tables name the same potentials, and compares the two against each other).  A parameter of
its own is named in the entry's ``parameters``: the kernels' ``PairParams`` takes its fields from
there, ``Params(potential_params={name: value})`` carries it from the user (validated against the
entry: a finite number > 0, read as ``p.<name>``), and ``pair_params`` fills the struct from it.
Yukawa's ``kappa`` keeps a field of its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["PairPotential", "POTENTIAL_TABLE", "POTENTIALS", "WCA_CUTOFF", "LJ_CUTOFF", "YUKAWA_CUTOFF",
           "get_potential"]

#: Cut-off of the WCA potential, 2^(1/6) sigma (paper eq. wca): the minimum of the LJ potential.
WCA_CUTOFF = 2.0 ** (1.0 / 6.0)
#: Default cut-off of the (shifted) Lennard-Jones option, in units of sigma.
LJ_CUTOFF = 2.5
#: Default cut-off of the Yukawa option, in units of sigma.
YUKAWA_CUTOFF = 3.0


@dataclass(frozen=True)
class PairPotential:
    """One pair potential: a row of :data:`POTENTIAL_TABLE`.

    Parameters
    ----------
    name : str
        The value of ``Params.potential`` that selects it.
    default_cutoff : float
        Cut-off in units of sigma when ``Params.cutoff`` is not given.
    energy : callable
        ``energy(r, p)``: phi(r), unshifted, in epsilon (r > 0 in sigma, a float or numpy array;
        p a Params-like object).
    force : callable
        ``force(r, p)``: -dphi/dr, the force magnitude along the pair axis in epsilon / sigma
        (positive: repulsive).
    parameters : tuple of str, default ()
        Parameters the potential reads besides sigma, epsilon and cutoff (Yukawa: "kappa", a Params
        field; any other name comes from ``Params.potential_params``).
    fixed_cutoff : bool, default False
        The potential is defined by its cut-off (WCA, eq. (wca)), which may not be changed.
    description : str, default ""
        One line for error messages and docs.
    """

    name: str
    default_cutoff: float
    energy: Callable
    force: Callable
    parameters: tuple[str, ...] = ()
    fixed_cutoff: bool = False
    description: str = ""

    def shift(self, p) -> float:
        """Constant added to phi so that the shifted potential vanishes at the cut-off, -phi(r_c).

        Parameters
        ----------
        p : Params
            Reads ``cutoff``, ``sigma``, ``epsilon`` and the potential's own fields.

        Returns
        -------
        float
            -phi(r_c), in epsilon (WCA: +epsilon, the 1/4 term of eq. (wca)).
        """
        return -float(self.energy(float(p.cutoff), p))

    def pair_energy(self, r, p):
        """Shifted pair energy phi(r) - phi(r_c) for r < r_c, 0 beyond (numpy; eq. (wca) for WCA).

        Parameters
        ----------
        r : float or array_like
            Pair distance(s), in sigma; > 0.
        p : Params
            Reads ``cutoff``, ``sigma``, ``epsilon`` and the potential's own fields.

        Returns
        -------
        numpy.ndarray
            Energies in epsilon, shaped like ``r``.
        """
        r = np.asarray(r, dtype=np.float64)
        inside = r < p.cutoff
        safe = np.where(inside, r, p.cutoff)
        return np.where(inside, self.energy(safe, p) + self.shift(p), 0.0)

    def pair_force(self, r, p):
        """Force magnitude -dphi/dr for r < r_c, 0 beyond (numpy; positive: repulsive).

        Parameters
        ----------
        r : float or array_like
            Pair distance(s), in sigma; > 0.
        p : Params
            Reads ``cutoff``, ``sigma``, ``epsilon`` and the potential's own fields.

        Returns
        -------
        numpy.ndarray
            Forces in epsilon / sigma, shaped like ``r``.
        """
        r = np.asarray(r, dtype=np.float64)
        inside = r < p.cutoff
        safe = np.where(inside, r, p.cutoff)
        return np.where(inside, self.force(safe, p), 0.0)


# ---- Lennard-Jones form (WCA and LJ): phi = 4 eps [(s/r)^12 - (s/r)^6]
def _lj_energy(r, p):
    sr6 = (p.sigma / r) ** 6
    return 4.0 * p.epsilon * (sr6 * sr6 - sr6)


def _lj_force(r, p):
    sr6 = (p.sigma / r) ** 6
    return 24.0 * p.epsilon * sr6 * (2.0 * sr6 - 1.0) / r


# ---- Yukawa (screened Coulomb; Dzubiella, Hoffmann & Loewen, PRE 65, 021402 (2002)):
#      phi = eps (s/r) exp(-kappa (r - s))
def _yukawa_energy(r, p):
    return p.epsilon * p.sigma / r * np.exp(-p.kappa * (r - p.sigma))


def _yukawa_force(r, p):
    return p.epsilon * p.sigma * np.exp(-p.kappa * (r - p.sigma)) * (1.0 / (r * r) + p.kappa / r)


POTENTIAL_TABLE: dict[str, PairPotential] = {
    "wca": PairPotential("wca", WCA_CUTOFF, _lj_energy, _lj_force, fixed_cutoff=True,
                         description="WCA (paper eq. wca): LJ cut at its minimum 2^(1/6) sigma and shifted up by eps"),
    "lj": PairPotential("lj", LJ_CUTOFF, _lj_energy, _lj_force,
                        description="Lennard-Jones 4 eps [(s/r)^12 - (s/r)^6], cut and shifted"),
    "yukawa": PairPotential("yukawa", YUKAWA_CUTOFF, _yukawa_energy, _yukawa_force, parameters=("kappa",),
                            description="Yukawa eps (s/r) exp(-kappa (r - s)), cut and shifted"),
}
#: Accepted values of ``Params.potential``.
POTENTIALS = tuple(POTENTIAL_TABLE)


def get_potential(name: str) -> PairPotential:
    """The table entry of a potential.

    Parameters
    ----------
    name : str
        One of :data:`POTENTIALS` (lower case); another name raises ``ValueError``.

    Returns
    -------
    PairPotential
    """
    try:
        return POTENTIAL_TABLE[name]
    except KeyError:
        raise ValueError(f"unknown potential {name!r}; one of {POTENTIALS}") from None
