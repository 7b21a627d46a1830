r"""The velocity spectrum of the particles: the active-turbulence measure.

Active and bacterial turbulence is told from a disordered gas by where the kinetic energy sits in
Fourier space (e.g. Wensink et al., PNAS 109, 14308 (2012)): a gas of independent velocities spreads
it evenly over the modes, a collective flow piles it up at small wave numbers.  Here the field is the
particles' own, with no coarse-graining grid: for one velocity component v_i (default: the transverse
one, as for :class:`~warplane.analysis.TransverseCoherence`) and the box's wave vectors
k = 2 pi (n_x, n_y) / L,

    v(k) = sum_i v_i exp(-i k . r_i),        S(k) = <|v(k)|^2> / <sum_i v_i^2>,

averaged over frames.  Since ``|v(k)|^2 = sum_i v_i^2 + sum_{i != j} v_i v_j cos(k . r_ij)``,
**independent velocities of zero mean give S(k) = 1 at every k != 0**, whatever the positions (for
Gaussian velocities ``|v(k)|^2`` / sum v^2 is exponentially distributed, so a mean over M independent
modes has the null standard error 1 / sqrt(M); k and -k carry the same mode).  A flow smooth on the
scale 2 pi / k gives S(k) >> 1 (a single mode of amplitude A on N particles: S = N / 2 at its k).  At
wave numbers above the flow's, S is the share of <v^2> that is not collective plus the collective share
seen through the positions' own disorder: a smooth field sampled at particle positions carries their
static structure factor S_pos(k) (1 for Poisson positions, small at k sigma << 2 pi in a dense liquid,
peaked near k sigma ~ 2 pi, zero off the reciprocal vectors of a lattice).  So S at short wavelengths
is not a clean measure of the uncorrelated share; compare runs at the same density and wavelength.

``shell_spectrum`` averages S over shells of ``|k|`` one lattice step 2 pi / L wide; ``band`` over the modes
with wavelengths in a fixed range (in sigma), which does not depend on the box by construction;
``energy_spectrum`` is the active-turbulence E(k): the kinetic energy per particle in a shell per unit
wave number, (1 / 2N^2) ``sum_shell <|v(k)|^2>`` / dk (Parseval: the N modes of a lattice's Brillouin
zone hold (1 / 2N) sum_i v_i^2 in all, so a gas puts <v^2> / 2N in each mode).

The sums are exact particle sums (no grid, no aliasing): exp(-i k . r) factorizes into its x and y
parts, so one frame costs a (2 n + 1) x N by N x (2 n + 1) complex matrix product, n = floor(L /
``wavelength_min``).
"""

from __future__ import annotations

import math

import numpy as np

from ._common import check_snapshot, positive

__all__ = ["VelocitySpectrum", "velocity_spectrum"]


def mode_power(x: np.ndarray, v: np.ndarray, L: float, n_max: int) -> np.ndarray:
    """``|v(k)|^2 = |sum_i v_i exp(-i k . r_i)|^2`` for k = 2 pi (a, b) / L, a, b = -n_max..n_max, as a
    (2 n_max + 1, 2 n_max + 1) array indexed [a + n_max, b + n_max]."""
    n = np.arange(-n_max, n_max + 1)
    k = (2.0 * np.pi / L) * n
    ex = np.exp(-1j * np.outer(k, np.asarray(x[:, 0], dtype=np.float64)))
    ey = np.exp(-1j * np.outer(k, np.asarray(x[:, 1], dtype=np.float64)))
    vk = (ex * np.asarray(v, dtype=np.float64)[None, :]) @ ey.T
    return vk.real ** 2 + vk.imag ** 2


class VelocitySpectrum:
    """S(k) of one velocity component, accumulated over frames (see the module docstring).

    ``accumulate(snapshot)`` adds a frame (all frames must have the same L); results are properties
    (``k``, ``shell_spectrum``, ``energy_spectrum``, ...) and :meth:`band`; they raise ``ValueError``
    before the first frame or when the component is identically zero.

    Parameters
    ----------
    wavelength_min : float, default 1.0
        The shortest wavelength kept, in sigma, in (0, L / 2]: modes with ``|k| <= 2 pi / wavelength_min``.
    component : {"y", "x"}, default "y"
        The velocity component: "y" (transverse) or "x" (along the drive, where the species' opposite
        drift dominates unless ``subtract_species_mean``).
    subtract_species_mean : bool, default False
        Subtract each species' mean velocity in each frame first (for "x": the drift u_d).
    """

    def __init__(self, wavelength_min: float = 1.0, component: str = "y", subtract_species_mean: bool = False):
        self.wavelength_min = positive("wavelength_min", wavelength_min)
        if component not in ("x", "y"):
            raise ValueError(f"component must be 'x' or 'y', got {component!r}")
        self.component = component
        self.subtract_species_mean = bool(subtract_species_mean)
        self.L = None
        self.n_max = None
        self.n_frames = 0
        self.n_particles = 0
        self._power = None          # sum over frames of |v(k)|^2
        self._square_sum = 0.0      # sum over frames of sum_i v_i^2

    def accumulate(self, snapshot) -> "VelocitySpectrum":
        """Add one frame.

        Parameters
        ----------
        snapshot : Snapshot
            Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) and box side ``L``
            (a :class:`warplane.Snapshot`); its L and N must match the earlier frames'.

        Returns
        -------
        VelocitySpectrum
            ``self``, for chaining.
        """
        x, vel, species, L = check_snapshot(snapshot)
        if len(x) == 0:
            raise ValueError("snapshot has no particles")
        if self.L is None:
            if self.wavelength_min > L / 2 * (1 + 1e-12):
                raise ValueError(f"wavelength_min must be in (0, L / 2 = {L / 2:g}], got {self.wavelength_min!r}")
            self.L, self.n_max, self.n_particles = L, int(math.floor(L / self.wavelength_min + 1e-9)), len(x)
            self._power = np.zeros((2 * self.n_max + 1,) * 2)
        elif abs(L - self.L) > 1e-9 * self.L:
            raise ValueError(f"frame has L = {L:g}; earlier frames had L = {self.L:g}")
        elif len(x) != self.n_particles:
            raise ValueError(f"frame has {len(x)} particles; earlier frames had {self.n_particles}")
        v = np.array(vel[:, 1 if self.component == "y" else 0], dtype=np.float64)
        if self.subtract_species_mean:
            for s in np.unique(species):
                m = species == s
                v[m] -= v[m].mean()
        self._power += mode_power(x, v, L, self.n_max)
        self._square_sum += float(np.sum(v * v))
        self.n_frames += 1
        return self

    def state_dict(self) -> dict:
        """The accumulated sums as numpy values (for :meth:`from_state_dict`: a checkpoint of a long run)."""
        return {"wavelength_min": np.float64(self.wavelength_min), "component": np.array(self.component),
                "subtract_species_mean": np.bool_(self.subtract_species_mean),
                "L": np.float64(np.nan if self.L is None else self.L), "n_frames": np.int64(self.n_frames),
                "n_particles": np.int64(self.n_particles), "square_sum": np.float64(self._square_sum),
                "power": np.zeros((0, 0)) if self._power is None else np.array(self._power)}

    @classmethod
    def from_state_dict(cls, state) -> "VelocitySpectrum":
        """The accumulator whose sums :meth:`state_dict` returned (it goes on accumulating bit for bit).

        Parameters
        ----------
        state : Mapping
            A dict from :meth:`state_dict` (or an ``npz`` holding its entries).

        Returns
        -------
        VelocitySpectrum
        """
        s = cls(float(state["wavelength_min"]), str(state["component"]), bool(state["subtract_species_mean"]))
        if int(state["n_frames"]):
            s.L, s.n_frames, s.n_particles = float(state["L"]), int(state["n_frames"]), int(state["n_particles"])
            s.n_max = int(math.floor(s.L / s.wavelength_min + 1e-9))
            s._power = np.array(state["power"], dtype=np.float64)
            s._square_sum = float(state["square_sum"])
        return s

    def _need(self):
        if self.n_frames == 0:
            raise ValueError("no frames accumulated")
        if self._square_sum <= 0.0:
            raise ValueError(f"the {self.component} velocity is identically zero: the spectrum is undefined")

    def _modes(self):
        """``|n|`` of every mode and the mask of the modes kept (0 < ``|k|`` <= 2 pi / wavelength_min)."""
        n = np.arange(-self.n_max, self.n_max + 1)
        nn = np.hypot(n[:, None], n[None, :])
        return nn, (nn > 0) & (nn <= self.L / self.wavelength_min + 1e-9)

    # ---- results
    @property
    def mode_spectrum(self) -> np.ndarray:
        """S(k) of every mode, [a + n_max, b + n_max] for k = 2 pi (a, b) / L (the k = 0 entry is
        the squared total velocity over the sum of squares)."""
        self._need()
        return self._power / self._square_sum

    @property
    def k(self) -> np.ndarray:
        """Shell centres ``|k|`` = 2 pi m / L, m = 1, 2, ..., in 1 / sigma."""
        return 2.0 * np.pi * self._shells()[2] / self.L

    def _shells(self):
        """(mean S, mode count, shell index m) of the shells m = 1, 2, ... of the kept modes."""
        self._need()
        nn, keep = self._modes()
        shell = np.rint(nn).astype(int)
        m = np.arange(1, int(shell[keep].max()) + 1)
        s = self.mode_spectrum
        mean = np.array([s[keep & (shell == j)].mean() for j in m])
        count = np.array([np.count_nonzero(keep & (shell == j)) for j in m])
        return mean, count, m

    @property
    def shell_spectrum(self) -> np.ndarray:
        """S averaged over the modes of each shell (``|n|`` rounded to m), at :attr:`k`: 1 for independent
        velocities."""
        return self._shells()[0]

    @property
    def shell_modes(self) -> np.ndarray:
        """Number of modes (k and -k both counted) in each shell."""
        return self._shells()[1]

    @property
    def shell_null_error(self) -> np.ndarray:
        """Standard error of :attr:`shell_spectrum` for independent Gaussian velocities (frames
        independent): 1 / sqrt(independent modes x frames), k and -k one mode."""
        return 1.0 / np.sqrt(np.maximum(self.shell_modes / 2.0, 1.0) * self.n_frames)

    @property
    def energy_spectrum(self) -> np.ndarray:
        """E(k) at :attr:`k`: (1 / 2N^2) sum over the shell's modes of ``<|v(k)|^2>``, per unit wave
        number (shell width 2 pi / L), in (epsilon / m) sigma; for this one component.  A single
        mode v = A sin(k . r) gives E dk = A^2 / 4, its kinetic energy per particle."""
        mean, count, _ = self._shells()
        per_mode = mean * self._square_sum / self.n_frames      # <|v(k)|^2>
        return per_mode * count / (2.0 * self.n_particles ** 2) / (2.0 * np.pi / self.L)

    def band(self, wavelength_lo: float, wavelength_hi: float) -> tuple[float, float, int]:
        """Mean S over the modes with wavelengths 2 pi / ``|k|`` in [``wavelength_lo``, ``wavelength_hi``)
        (sigma): (mean, null standard error, number of modes).  Fixed wavelengths do not depend on the
        box: 1 for independent velocities at any L.

        Parameters
        ----------
        wavelength_lo, wavelength_hi : float
            The band, wavelength_min <= lo < hi, in sigma.

        Returns
        -------
        tuple of (float, float, int)
        """
        self._need()
        lo = positive("wavelength_lo", wavelength_lo)
        hi = positive("wavelength_hi", wavelength_hi)
        if not lo < hi:
            raise ValueError(f"wavelength_lo must be < wavelength_hi, got {lo!r} and {hi!r}")
        if lo < self.wavelength_min * (1 - 1e-12):
            raise ValueError(f"wavelength_lo must be >= wavelength_min = {self.wavelength_min:g}, got {lo!r}")
        nn, keep = self._modes()
        lam = np.divide(self.L, nn, out=np.full_like(nn, np.inf), where=nn > 0)
        m = keep & (lam >= lo) & (lam < hi)
        count = int(np.count_nonzero(m))
        if count == 0:
            raise ValueError(f"no mode of the L = {self.L:g} box has a wavelength in [{lo:g}, {hi:g})")
        return float(self.mode_spectrum[m].mean()), 1.0 / math.sqrt(max(count / 2.0, 1.0) * self.n_frames), count

    def plot(self, ax=None, **kw):
        """S against ``|k|`` on log axes, the independent-velocity value 1 dashed.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or None, default None
            Axes to draw into; None: a new figure.
        **kw : Any
            Passed to ``ax.loglog``.

        Returns
        -------
        matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(4, 3))
        ax.loglog(self.k, self.shell_spectrum, **kw)
        ax.axhline(1.0, color="0.5", ls="--", lw=0.8)
        ax.set_xlabel(r"$|k|\sigma$")
        ax.set_ylabel(rf"$S_{self.component}(k)$")
        return ax


def velocity_spectrum(snapshots, wavelength_min: float = 1.0, component: str = "y",
                      subtract_species_mean: bool = False) -> VelocitySpectrum:
    """:class:`VelocitySpectrum` accumulated over an iterable of snapshots (at least one).

    Parameters
    ----------
    snapshots : iterable of Snapshot
        Frames of one run (same L and N).
    wavelength_min : float, default 1.0
        The shortest wavelength kept, in sigma, in (0, L / 2].
    component : {"y", "x"}, default "y"
        The velocity component.
    subtract_species_mean : bool, default False
        Subtract each species' mean velocity per frame first.

    Returns
    -------
    VelocitySpectrum
    """
    s = VelocitySpectrum(wavelength_min, component, subtract_species_mean)
    for snap in snapshots:
        s.accumulate(snap)
    if s.n_frames == 0:
        raise ValueError("snapshots must contain at least one snapshot")
    return s
