"""Model parameters of the oppositely driven binary mixture (Ikeda, Wada & Hayakawa, EPL 99, 68005).

Units are the paper's: energy ``epsilon``, length ``sigma``, mass ``mass`` (all default 1).
The equation of motion (paper eq. cov) is

    m dv_i/dt = -a_x (u_i - s_i V0) e_x - a_y v_i e_y - sum_j dphi(|x_i - x_j|)/dx_i

The paper gives only the ratio a_y/a_x (``friction_ratio``) and V0 = F/a_x; it never states a_x
itself, so ``ax`` defaults to 1.0.

This module does not touch Warp.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from .limits import MAX_STEPS
from .potentials import LJ_CUTOFF, POTENTIAL_TABLE, POTENTIALS, WCA_CUTOFF, YUKAWA_CUTOFF
from .validation import require_choice, require_int, require_real

__all__ = ["Params", "POTENTIALS", "WCA_CUTOFF", "LJ_CUTOFF", "YUKAWA_CUTOFF"]

#: Largest time step accepted, in units of sqrt(m sigma^2 / epsilon).  The paper uses 0.001.
DT_MAX = 0.01
#: Above this time step a warning is issued (the WCA core is stiff at |v| ~ 6).
DT_WARN = 0.005
#: Closest lattice spacing of the initial protocol, in sigma: denser boxes start with overlaps
#: whose WCA forces cannot be integrated at any sensible dt.
MIN_LATTICE_SPACING = 0.85


def _number(name: str, value: Any, *, low: float | None = None, low_open: bool = False,
            high: float | None = None, note: str | None = None) -> float:
    """A real scalar parameter as float (:func:`warplane.validation.require_real`, named "parameter 'name'")."""
    return require_real(f"parameter '{name}'", value, low, high, low_open=low_open, note=note)


def _finite_at(pot, params, r: float) -> bool:
    """Whether the potential's energy and force at distance ``r`` are finite numbers."""
    import numpy as np

    try:
        with np.errstate(all="ignore"):
            return bool(np.isfinite(pot.energy(float(r), params)) and np.isfinite(pot.force(float(r), params)))
    except (OverflowError, ZeroDivisionError):
        return False


@dataclass(frozen=True)
class Params:
    """Validated parameters of one state point (paper eqs. (cov) and (wca)).

    All values are checked when the object is built (a ``ValueError`` names the parameter and the
    allowed range); the object is frozen, :meth:`replace` makes a validated copy.  Units: length
    sigma, energy epsilon, mass m, time sqrt(m sigma^2 / epsilon), velocity sqrt(epsilon / m).

    Parameters
    ----------
    L : float, default 80.0
        Side of the periodic square box, in sigma.  Must be >= 4 ``cutoff``.
    density : float, default 1.0
        Number density rho = N / L^2, in 1/sigma^2; > 0.  N = density * L^2 must come out an even
        integer >= 2 (half the particles s = +1, half s = -1), and the initial square lattice must
        have a spacing >= 0.85 sigma.
    V0 : float, default 4.0
        Drive speed V0 = F / a_x of eq. (cov) (the paper's tilde V0), in sqrt(epsilon / m); >= 0.
        Species s = +1 are driven to +x, s = -1 to -x.
    ax : float, default 1.0
        Longitudinal friction coefficient a_x of eq. (cov), in sqrt(m epsilon) / sigma; >= 0.
        Not stated in the paper, which gives only a_y / a_x.
    friction_ratio : float, default 1.0
        a_y / a_x, the transverse over the longitudinal friction of eq. (cov); >= 0 (0 allowed).
    mass : float, default 1.0
        Particle mass m (common to all particles); > 0.
    sigma : float, default 1.0
        Particle diameter sigma of eq. (wca); > 0.
    epsilon : float, default 1.0
        Interaction energy epsilon of eq. (wca); > 0.
    dt : float, default 0.001
        Velocity-Verlet time step, in sqrt(m sigma^2 / epsilon); in (0, 0.01 tau] with
        tau = sqrt(mass sigma^2 / epsilon).  A ``RuntimeWarning`` is issued above 0.005 tau.
        The paper uses 0.001.
    potential : str, default "wca"
        Pair potential, one of ``POTENTIALS`` (case-insensitive): "wca" (eq. (wca), LJ cut at
        2^(1/6) sigma and shifted by +epsilon), "lj" (Lennard-Jones, cut at 2.5 sigma by default,
        shifted) or "yukawa" (epsilon (sigma/r) exp(-kappa (r - sigma)), cut at 3 sigma by default,
        shifted); see :mod:`warplane.potentials`.
    v_init : float, default 6.0
        Speed ``|v_i|`` of the initial velocities (random directions), in sqrt(epsilon / m); >= 0.
        The paper uses 6.
    init_steps : int, default 1000
        Steps of undamped, undriven integration in the initial protocol; an integer in [0, 10^12]
        (:data:`warplane.limits.MAX_STEPS`, the bound of a run's steps).  The
        paper uses 1000.
    kappa : float or None, default None
        Inverse screening length of the Yukawa potential, in 1/sigma; > 0.  Required for, and only
        accepted with, ``potential="yukawa"``.
    cutoff : float or None, default None
        Interaction cut-off radius r_c, in sigma; > 0.  None: the potential's own (2^(1/6) sigma
        for WCA, 2.5 sigma for LJ, 3 sigma for Yukawa).  WCA's cut-off is fixed at 2^(1/6) sigma
        (use "lj" for another).  phi is shifted so that phi(r_c) = 0.
    potential_params : mapping of str to float, optional
        The parameters of a pair potential that its row of :data:`warplane.potentials.POTENTIAL_TABLE`
        names (``PairPotential.parameters``) other than ``kappa``, which has a field of its own; each a
        finite number > 0, read as ``params.<name>``.  Required for, and only accepted with, the
        potential that names them; stored as sorted (name, value) pairs.  The built-in potentials
        have none.
    """

    L: float = 80.0
    density: float = 1.0
    V0: float = 4.0
    ax: float = 1.0
    friction_ratio: float = 1.0
    mass: float = 1.0
    sigma: float = 1.0
    epsilon: float = 1.0
    dt: float = 0.001
    potential: str = "wca"
    v_init: float = 6.0
    init_steps: int = 1000
    kappa: float | None = None
    cutoff: float | None = None
    potential_params: Any = ()

    def __getattr__(self, name: str):
        """A potential's own parameter (``potential_params``) read as an attribute, ``params.alpha``."""
        if not name.startswith("_"):
            for key, value in object.__getattribute__(self, "__dict__").get("potential_params", ()):
                if key == name:
                    return value
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        set_("sigma", _number("sigma", self.sigma, low=0.0, low_open=True))
        set_("epsilon", _number("epsilon", self.epsilon, low=0.0, low_open=True))
        set_("mass", _number("mass", self.mass, low=0.0, low_open=True))
        set_("potential", require_choice("parameter 'potential'", self.potential, POTENTIALS, casefold=True))
        self._check_potential_parameters()
        min_L = 4.0 * self.cutoff
        set_("L", _number("L", self.L, low=min_L, note="4 interaction cut-offs"))
        set_("density", _number("density", self.density, low=0.0, low_open=True))
        set_("V0", _number("V0", self.V0, low=0.0))
        set_("ax", _number("ax", self.ax, low=0.0))
        set_("friction_ratio", _number("friction_ratio", self.friction_ratio, low=0.0))
        tau = math.sqrt(self.mass * self.sigma ** 2 / self.epsilon)
        set_("dt", _number("dt", self.dt, low=0.0, low_open=True, high=DT_MAX * tau,
                           note="stability of the WCA core"))
        if self.dt > DT_WARN * tau:
            warnings.warn(f"dt = {self.dt} is large for the stiff WCA core (paper: 0.001); "
                          "watch the energy conservation", RuntimeWarning, stacklevel=3)
        set_("v_init", _number("v_init", self.v_init, low=0.0))
        set_("init_steps", require_int("parameter 'init_steps'", self.init_steps, low=0, high=MAX_STEPS,
                                       integral_float=True))   # as run steps: see warplane.limits
        # particle number: an even integer
        n_float = self.density * self.L ** 2
        n = round(n_float)
        if abs(n_float - n) > 1e-6 * max(1.0, n_float):
            raise ValueError(f"parameter 'density': density * L^2 = {n_float:.6g} must be an integer "
                             "particle number N")
        if n < 2 or n % 2:
            raise ValueError(f"parameter 'density': N = density * L^2 = {n} must be even and >= 2 "
                             "(half the particles have s=+1, half s=-1)")
        spacing = self.L / math.ceil(math.sqrt(n))
        if spacing < MIN_LATTICE_SPACING * self.sigma:
            n_max = int((self.L / (MIN_LATTICE_SPACING * self.sigma)) ** 2)
            raise ValueError(
                f"parameter 'density': the initial square lattice would have spacing {spacing:.3f} sigma "
                f"< {MIN_LATTICE_SPACING} sigma; allowed: density <= {n_max / self.L ** 2:.4g} for L = {self.L:g}")

    # ---- derived values -------------------------------------------------------------------
    @property
    def N(self) -> int:
        """Number of particles, density * L^2."""
        return round(self.density * self.L ** 2)

    @property
    def ay(self) -> float:
        """Transverse friction a_y = friction_ratio * a_x."""
        return self.friction_ratio * self.ax

    @property
    def default_cutoff(self) -> float:
        """The potential's own cut-off radius (absolute units: its table value times sigma)."""
        return POTENTIAL_TABLE[self.potential].default_cutoff * self.sigma

    @property
    def energy_shift(self) -> float:
        """Constant added to phi so that phi(cutoff) = 0 (WCA: +epsilon)."""
        return POTENTIAL_TABLE[self.potential].shift(self)

    def _check_potential_parameters(self) -> None:
        """Validate ``kappa`` and ``cutoff`` for the potential; resolve the default cut-off."""
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        pot = POTENTIAL_TABLE[self.potential]
        if "kappa" in pot.parameters:
            if self.kappa is None:
                raise ValueError(f"parameter 'kappa' is required for potential {self.potential!r}: the inverse "
                                 "screening length in 1/sigma, a finite number > 0 (e.g. kappa = 4.0)")
            set_("kappa", _number("kappa", self.kappa, low=0.0, low_open=True,
                                  note="inverse screening length, 1/sigma"))
        elif self.kappa is not None:
            raise ValueError(f"parameter 'kappa' applies only to potential 'yukawa', not {self.potential!r}; "
                             f"leave it out (got {self.kappa!r})")
        own = tuple(name for name in pot.parameters if name != "kappa")
        given = self.potential_params
        if given is None:
            given = ()
        if isinstance(given, Mapping):
            given = tuple(given.items())
        try:
            given = dict(given)
        except (TypeError, ValueError):
            raise ValueError("parameter 'potential_params' must be a mapping of parameter names to numbers, "
                             f"got {self.potential_params!r}") from None
        unknown = sorted(set(map(str, given)) - set(own))
        if unknown:
            raise ValueError(f"parameter 'potential_params': {unknown} not parameters of potential "
                             f"{self.potential!r}; allowed: {list(own) or 'none'}")
        missing = [name for name in own if name not in given]
        if missing:
            raise ValueError(f"parameter 'potential_params' needs {missing} for potential {self.potential!r}: "
                             "each a finite number > 0")
        set_("potential_params", tuple(sorted(
            (name, _number(f"potential_params['{name}']", given[name], low=0.0, low_open=True)) for name in own)))
        default = self.default_cutoff
        if self.cutoff is None:
            set_("cutoff", default)
            return
        rc = _number("cutoff", self.cutoff, low=0.0, low_open=True, note="in sigma")
        if pot.fixed_cutoff:
            if abs(rc - default) > 1e-6 * default:
                raise ValueError(f"parameter 'cutoff' of potential {self.potential!r} is fixed at 2^(1/6) sigma = "
                                 f"{default:.6g} (WCA is the LJ potential cut at its minimum), got {rc!r}; "
                                 "use potential = 'lj' for another cut-off")
            rc = default
        if not _finite_at(pot, self, rc):
            # the smallest cut-off (in sigma, to 3 digits) at which the potential is a finite number
            lo, hi = math.log(rc / self.sigma), math.log(default / self.sigma)
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if _finite_at(pot, self, math.exp(mid) * self.sigma) else (mid, hi)
            raise ValueError(f"parameter 'cutoff' = {rc!r} is too small for potential {self.potential!r}: "
                             f"phi(cutoff) overflows; allowed: a finite cutoff > 0 at which phi is a finite "
                             f"number, here >= {math.exp(hi):.3g} sigma (default {default:g})")
        set_("cutoff", rc)

    # ---- conversion -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The fields as a dict.

        ``kappa`` and ``potential_params`` are left out where unused (``potential_params`` as a dict
        where used), and so is the default ``cutoff`` of WCA and LJ, so that
        the files of runs made before these keys existed (checkpoints, run and sweep configurations)
        compare equal to their parameters.

        Returns
        -------
        dict
            Field name -> value; ``Params.from_dict(p.to_dict()) == p``.
        """
        d = dataclasses.asdict(self)
        if d["kappa"] is None:
            del d["kappa"]
        if d["potential_params"]:
            d["potential_params"] = dict(d["potential_params"])
        else:
            del d["potential_params"]
        if self.potential in ("wca", "lj") and d["cutoff"] == self.default_cutoff:
            del d["cutoff"]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Params":
        """Build from a mapping of field names to values.

        Parameters
        ----------
        data : Mapping[str, Any]
            Field name -> value (see :class:`Params`); missing fields take their defaults.  Unknown
            keys raise ``ValueError`` listing the allowed keys.

        Returns
        -------
        Params
            The validated parameters.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"parameters must be a table/mapping, got {type(data).__name__}")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; allowed: {names}")
        return cls(**dict(data))

    @classmethod
    def from_toml(cls, path: str | Path, table: str | None = None) -> "Params":
        """Load from a TOML file.

        Parameters
        ----------
        path : str or pathlib.Path
            The TOML file (UTF-8).  A missing or malformed file raises ``ValueError``.
        table : str or None, default None
            Read the sub-table of this name (e.g. "params"); None: the top level.  The keys must be
            fields of :class:`Params` (see :meth:`from_dict`).

        Returns
        -------
        Params
            The validated parameters.
        """
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise ValueError(f"parameter file {str(path)!r} does not exist") from None
        except UnicodeDecodeError as err:
            raise ValueError(f"parameter file {str(path)!r} is not UTF-8 text (byte {err.start})") from None
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"parameter file {str(path)!r} is not valid TOML: {err}") from None
        except OSError as err:
            raise OSError(err.errno, f"could not read the parameter file {str(path)!r}: "
                                     f"{err.strerror or err}") from None
        if table is not None:
            if table not in data:
                raise ValueError(f"parameter file {str(path)!r} has no [{table}] table")
            data = data[table]
        return cls.from_dict(data)

    def replace(self, **changes: Any) -> "Params":
        """A copy with some fields changed, validated again.

        A default cut-off follows a change of ``potential`` or ``sigma``.

        Parameters
        ----------
        **changes : Any
            Field name -> new value (any field of :class:`Params`).

        Returns
        -------
        Params
            The new, validated parameters.
        """
        if "cutoff" not in changes and self.cutoff == self.default_cutoff:
            changes["cutoff"] = None
        return dataclasses.replace(self, **changes)
