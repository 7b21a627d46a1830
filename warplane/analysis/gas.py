r"""Collective against gas-like transverse motion: the same-cell correlation of v.

The paper's Fig. 4 separates a "turbulence-like" phase (large-scale convective flow) from a "uniform
gas-like" phase (high kinetic temperature, no collective motion).  C_yy's first zeros cannot tell
them apart in a periodic box, since they scale with L (docs/reproduction.md, "Correlation lengths and
box size").  A
measure that does not need the box's largest scales: tile the box by square cells of ~2 sigma (as
:func:`~warplane.analysis.velocity_field` does) and ask how much of the transverse velocity v_i of a
particle is shared by the other particles of its cell.  With V_c = (1/n_c) sum_{i in c} v_i,

    sum_c n_c^2 V_c^2 = sum_i v_i^2 + S,        S = sum_c sum_{i != j in c} v_i v_j,

and the **transverse coherence**

    kappa = [S / P] / [(1/N) sum_i v_i^2],      P = sum_c n_c (n_c - 1)  (ordered same-cell pairs),

is the correlation coefficient of v between two particles of one cell, the sums taken over all
accumulated frames.  Independent velocities (a gas with no collective motion) give E[S] = 0, so
kappa = 0 within the null standard error

    se_0 = sqrt(2 sum_c sum_{i != j in c} v_i^2 v_j^2) / (P <v^2>)   (-> sqrt(2 / P) for equal variances),

frames counted as independent (true when they are further apart than the velocity correlation time,
~1/a_y).  A velocity field smooth on the cell scale (v_i = v(x_i) with a wavelength lambda >> cell)
gives kappa -> 1 - O((cell / lambda)^2).  kappa is local (pairs closer than a cell diagonal), so it
does not depend on L when the physics does not: it is the normalized form of the ratio
<V_c^2>_cells / <v_i^2> of the coarse-grained to the per-particle variance (~ 1/n for a gas of n
particles per cell, -> 1 for collective flow), which is kept as ``variance_ratio``.

The mean of v is not subtracted (sum_i v_i = 0 in the steady state), unless ``subtract_mean=True``
(each frame's mean over particles).
"""

from __future__ import annotations

import math

import numpy as np

from ._common import check_snapshot, n_bins, pair_blocks, positive
from .fields import cell_sums

__all__ = ["TransverseCoherence", "transverse_coherence", "coherence_phase", "GAS_COHERENCE_MAX",
           "SpeciesDemixing", "species_demixing", "demixing_phase", "GAS_DEMIXING_MAX"]

#: A disordered flowing run with transverse coherence kappa below this is gas-like
#: (:func:`coherence_phase`).  NaN: no threshold chosen -- in the runs of
#: media/reproduction/run_gas_criterion.py (L = 20, 40, 80) and the stored L = 80 snapshots, kappa of the
#: turbulence-like flows grows with L (0.09, 0.29, 0.62 at (4, 0), the same protocol), at L = 40 the hot
#: a_y/a_x = 1 states (0.21-0.27) lie within a block error of them, and at L = 80 those states are still
#: lanes at t = 800-3200 (docs/reproduction.md, "The gas-like phase"), so no value separates the two
#: independently of the box.
GAS_COHERENCE_MAX = float("nan")

#: A disordered flowing run whose species demixing psi (:class:`SpeciesDemixing`, first shell) is below
#: this is gas-like (:func:`demixing_phase`): its species are mixed at the scale of one particle, within
#: a tenth of the way from a uniform mixture (psi = 0 at any L) to full demixing.  Chosen from data
#: (docs/reproduction.md, "The gas-like phase"): the randomly mixed no-flow runs of the L = 80 diagram
#: have psi <= 0.045; the hot (V0, a_y/a_x) = (20, 0) flow psi = 0.052, 0.059, 0.066 at L = 20, 40, 80
#: (float64 CPU runs; 0.065 in the float32 GPU run at L = 80) -- nearly independent of the box, where
#: kappa grows fourfold (0.06, 0.14, 0.23); every flowing run at V0 <= 10 has psi > 0.19 (L = 20-80).
#: (Less mixed flows' psi does grow with L: 0.14 and 0.21 at (20, 0.5), L = 40 and 80.)
#: There is no gap at V0 = 20: along it (L = 80) psi rises steadily with a_y/a_x (0.065, 0.080, 0.107,
#: 0.129, 0.23 at 0-0.5, lanes 0.51 at 1), so this value places the edge of a crossover, between
#: a_y/a_x = 0.1 and 0.2 there.
GAS_DEMIXING_MAX = 0.1


class TransverseCoherence:
    """Same-cell correlation coefficient kappa of the transverse velocity, accumulated over frames.

    ``accumulate(snapshot)`` adds a frame (all frames must have the same L); the results are
    properties (``coherence``, ``null_error``, ``variance_ratio``, ...), which raise ``ValueError``
    before the first frame or when the transverse velocity is identically zero.

    Parameters
    ----------
    cell_size : float, default 2.0
        Cell width, in sigma; > 0 and <= L: n = round(L / cell_size) cells per side (width L / n),
        as in :class:`~warplane.analysis.VelocityCorrelation`.
    subtract_mean : bool, default False
        Subtract each frame's mean transverse velocity (over particles) first.
    component : {"y", "x"}, default "y"
        The velocity component: "y" (transverse, the criterion) or "x" (along the drive; there the
        species' opposite drift dominates, so read it with care).
    """

    _FIELDS = ("pair_sum", "pair_count", "pair_var", "square_sum", "particles", "cell_var_sum", "cells",
               "cell_mean_inverse_count")

    def __init__(self, cell_size: float = 2.0, subtract_mean: bool = False, component: str = "y"):
        self.cell_size = positive("cell_size", cell_size)
        self.subtract_mean = bool(subtract_mean)
        if component not in ("x", "y"):
            raise ValueError(f"component must be 'x' or 'y', got {component!r}")
        self.component = component
        self.L = None
        self.n = None
        self.n_frames = 0
        for k in self._FIELDS:
            setattr(self, "_" + k, 0.0)

    def accumulate(self, snapshot) -> "TransverseCoherence":
        """Add one frame.

        Parameters
        ----------
        snapshot : Snapshot
            Any object with ``positions``, ``velocities`` (N, 2), ``species`` (N,) and box side ``L``
            (a :class:`warplane.Snapshot`); its L must match the earlier frames'.

        Returns
        -------
        TransverseCoherence
            ``self``, for chaining.
        """
        x, vel, _, L = check_snapshot(snapshot)
        if len(x) == 0:
            raise ValueError("snapshot has no particles")
        n = n_bins(L, self.cell_size, "cell_size")
        if self.L is None:
            self.L, self.n = L, n
        elif abs(L - self.L) > 1e-9 * self.L:
            raise ValueError(f"frame has L = {L:g}; earlier frames had L = {self.L:g}")
        v = vel[:, 1 if self.component == "y" else 0]
        if self.subtract_mean:
            v = v - v.mean()
        v2 = v * v
        count, sums = cell_sums(x, np.stack([v, v2, v2 * v2], axis=1), L, n)
        s1, s2, s4 = sums
        occ = count > 0
        self._pair_sum += float(np.sum(s1 * s1 - s2))
        self._pair_count += float(np.sum(count * (count - 1.0)))
        self._pair_var += float(2.0 * np.sum(s2 * s2 - s4))
        self._square_sum += float(np.sum(v2))
        self._particles += float(len(v))
        self._cell_var_sum += float(np.sum((s1[occ] / count[occ]) ** 2))
        self._cells += float(np.count_nonzero(occ))
        self._cell_mean_inverse_count += float(np.sum(1.0 / count[occ]))
        self.n_frames += 1
        return self

    # ---- state, as VelocityCorrelation's (to continue across a checkpoint)
    def state_dict(self) -> dict:
        """The accumulated sums as numpy scalars (for :meth:`from_state_dict`)."""
        out = {"cell_size": np.float64(self.cell_size), "subtract_mean": np.bool_(self.subtract_mean),
               "component": np.array(self.component), "L": np.float64(np.nan if self.L is None else self.L),
               "n": np.int64(0 if self.n is None else self.n), "n_frames": np.int64(self.n_frames)}
        out.update({k: np.float64(getattr(self, "_" + k)) for k in self._FIELDS})
        return out

    @classmethod
    def from_state_dict(cls, state) -> "TransverseCoherence":
        """The accumulator whose sums :meth:`state_dict` returned.

        Parameters
        ----------
        state : Mapping
            A dict from :meth:`state_dict` (or an ``npz`` holding its entries).

        Returns
        -------
        TransverseCoherence
        """
        c = cls(cell_size=float(state["cell_size"]), subtract_mean=bool(state["subtract_mean"]),
                component=str(state["component"]))
        if int(state["n_frames"]):
            c.L, c.n, c.n_frames = float(state["L"]), int(state["n"]), int(state["n_frames"])
            for k in cls._FIELDS:
                setattr(c, "_" + k, float(state[k]))
        return c

    def _need(self):
        if self.n_frames == 0:
            raise ValueError("no frames accumulated")
        if self._square_sum <= 0.0:
            raise ValueError(f"the {self.component} velocity is identically zero: the coherence is undefined")
        if self._pair_count <= 0.0:
            raise ValueError("no cell holds two particles: the coherence is undefined (use larger cells)")

    # ---- results
    @property
    def mean_square(self) -> float:
        """Per-particle <v^2> over all frames, in epsilon / m."""
        self._need()
        return self._square_sum / self._particles

    @property
    def coherence(self) -> float:
        """kappa = <v_i v_j>_{same cell, i != j} / <v^2>: 0 for independent velocities, 1 for a flow
        uniform on the cell scale (negative: neighbours move against each other)."""
        self._need()
        return (self._pair_sum / self._pair_count) / self.mean_square

    @property
    def null_error(self) -> float:
        """Standard error of ``coherence`` for independent velocities of the measured variances
        (frames independent): sqrt(2 sum_{i != j} v_i^2 v_j^2) / (P <v^2>)."""
        self._need()
        return math.sqrt(max(self._pair_var, 0.0)) / (self._pair_count * self.mean_square)

    @property
    def pairs_per_frame(self) -> float:
        """Mean number P / frames of ordered same-cell pairs per frame."""
        self._need()
        return self._pair_count / self.n_frames

    @property
    def variance_ratio(self) -> float:
        """<V_c^2> over occupied cells and frames divided by <v^2>: the un-normalized candidate,
        = ``gas_variance_ratio`` for independent velocities, 1 for a flow uniform on the cell scale."""
        self._need()
        return (self._cell_var_sum / self._cells) / self.mean_square

    @property
    def gas_variance_ratio(self) -> float:
        """<1/n_c> over occupied cells and frames: ``variance_ratio``'s expectation for independent
        velocities of equal variance (~ 1/particles per cell; 0.26 for 2 sigma cells at rho = 1)."""
        self._need()
        return self._cell_mean_inverse_count / self._cells

    def as_fields(self, prefix: str = "transverse_coherence") -> dict:
        """The results as plain floats for a sweep point file: ``{prefix}``, ``{prefix}_error``
        (null standard error), ``{prefix}_cell``, ``{prefix}_frames``; all None (frames 0) when there is
        no frame or the velocity is identically zero (a static box).

        Parameters
        ----------
        prefix : str, default "transverse_coherence"
            Name of the main field; the others append ``_error``, ``_cell``, ``_frames``.

        Returns
        -------
        dict
        """
        try:
            val, err = self.coherence, self.null_error
        except ValueError:
            val = err = None
        return {prefix: val, f"{prefix}_error": err,
                f"{prefix}_cell": None if self.L is None else self.L / self.n,
                f"{prefix}_frames": int(self.n_frames)}

    def plot(self, ax=None, **kw):
        """kappa as a horizontal bar, the band of independent velocities (+-2 ``null_error``) shaded;
        for a figure across state points draw ``coherence`` yourself.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or None, default None
            Axes to draw into; None: a new figure.
        **kw : Any
            Passed to ``ax.barh``.

        Returns
        -------
        matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(4, 1.6))
        k, e = self.coherence, self.null_error
        ax.axvspan(-2 * e, 2 * e, color="0.85", label="independent velocities (±2 s.e.)")
        ax.barh([0], [k], height=0.5, **kw)
        ax.axvline(0, color="0.5", lw=0.5)
        ax.set_xlim(min(-0.1, k - 0.1), 1.05)
        ax.set_yticks([])
        ax.set_xlabel(r"transverse coherence $\kappa$")
        ax.legend(frameon=False, fontsize="small", loc="upper left")
        return ax


def transverse_coherence(snapshots, cell_size: float = 2.0, subtract_mean: bool = False,
                         component: str = "y") -> TransverseCoherence:
    """:class:`TransverseCoherence` accumulated over an iterable of snapshots (at least one).

    Parameters
    ----------
    snapshots : iterable of Snapshot
        Frames of one run (same L).
    cell_size : float, default 2.0
        Cell width, in sigma, in (0, L].
    subtract_mean : bool, default False
        Subtract each frame's mean velocity first.
    component : {"y", "x"}, default "y"
        The velocity component.

    Returns
    -------
    TransverseCoherence
    """
    c = TransverseCoherence(cell_size, subtract_mean, component)
    for s in snapshots:
        c.accumulate(s)
    if c.n_frames == 0:
        raise ValueError("snapshots must contain at least one snapshot")
    return c


def coherence_phase(phase: str, phi: float, phi_std: float, coherence, threshold: float | None = None) -> str:
    """The label of a disordered flowing run split by its transverse coherence: "gas" below the threshold,
    "turbulence" at or above it; every other label is returned unchanged.

    A run counts as disordered flow when :func:`~warplane.analysis.classify_features` called it
    "turbulence" or "gas" with Phi < PHI_ORDERED and std Phi < PHI_FLUCTUATION (the branch that C_yy
    decides today; runs whose Phi spikes, Fig. 5, stay turbulence-like).

    Parameters
    ----------
    phase : str
        The label from :func:`~warplane.analysis.classify_features`.
    phi, phi_std : float
        Mean and standard deviation of Phi(t) over the window (the features the label came from).
    coherence : float or None
        kappa of the window (:attr:`TransverseCoherence.coherence`); None or NaN: ``phase`` unchanged.
    threshold : float or None, default None
        The kappa below which the flow is gas-like; None: :data:`GAS_COHERENCE_MAX` (NaN, that is no
        split, while no threshold is chosen).

    Returns
    -------
    str
    """
    return _split_disordered(phase, phi, phi_std, coherence, GAS_COHERENCE_MAX if threshold is None else threshold)


def demixing_phase(phase: str, phi: float, phi_std: float, demixing, threshold: float | None = None) -> str:
    """The label of a disordered flowing run split by its species demixing psi: "gas" below the
    threshold (species mixed at the particle scale), "turbulence" at or above it; every other label is
    returned unchanged.  The same split as :func:`coherence_phase`, by psi instead of kappa: the runs
    it applies to are those :func:`~warplane.analysis.classify_features` called "turbulence" or "gas"
    with Phi < PHI_ORDERED and std Phi < PHI_FLUCTUATION.

    Parameters
    ----------
    phase : str
        The label from :func:`~warplane.analysis.classify_features`.
    phi, phi_std : float
        Mean and standard deviation of Phi(t) over the window.
    demixing : float or None
        psi of the window (:attr:`SpeciesDemixing.demixing`); None or NaN: ``phase`` unchanged.
    threshold : float or None, default None
        The psi below which the flow is gas-like; None: :data:`GAS_DEMIXING_MAX`.

    Returns
    -------
    str
    """
    return _split_disordered(phase, phi, phi_std, demixing, GAS_DEMIXING_MAX if threshold is None else threshold)


def _split_disordered(phase, phi, phi_std, value, threshold) -> str:
    """"gas" / "turbulence" for a disordered flowing run by ``value`` < ``threshold``; else ``phase``."""
    from .phases import PHI_FLUCTUATION, PHI_ORDERED

    thr = float(threshold)
    if phase not in ("turbulence", "gas") or value is None or not math.isfinite(float(value)):
        return phase
    if not (phi < PHI_ORDERED and phi_std < PHI_FLUCTUATION) or not math.isfinite(thr):
        return phase
    return "gas" if float(value) < thr else "turbulence"


class SpeciesDemixing:
    r"""Local demixing of the two species: how much more often than chance two neighbours are alike.

    The second candidate for the gas-like criterion, from positions and species
    only: a uniform gas-like mixture has its species mixed at the scale of one particle, lanes and
    the turbulence-like flow's bent lanes and domains do not.  Over the neighbour pairs of a frame
    (unordered pairs closer than ``r_shell``, minimum image; the default 1.5 sigma is the first
    minimum of g(r) of the WCA fluid at rho sigma^2 = 1, so the first shell), with f the fraction of
    pairs of equal species accumulated over frames and f_0 = sum_s n_s (n_s - 1) / (N (N - 1)) its
    expectation for species assigned at random to the same positions,

        psi = (f - f_0) / (1 - f_0),

    0 for a random mixture (any box, any density), 1 when no pair of neighbours differs; for
    alternating stripes w lattice rows wide on a square lattice (4 unordered first-shell pairs a
    site, 3 of them across a stripe edge for the sites of an edge row) f = 1 - 3 / (4 w).
    Like :class:`TransverseCoherence` the measure is local, so it does not depend on L where the
    structure does not.  Pairs are found through square cells at least ``r_shell`` wide (O(N) a
    frame; brute force when fewer than 3 cells fit across the box).

    Parameters
    ----------
    r_shell : float, default 1.5
        Neighbour distance, in sigma; > 0 and < L / 2.
    """

    def __init__(self, r_shell: float = 1.5):
        self.r_shell = positive("r_shell", r_shell)
        self.L = None
        self.n_frames = 0
        self._same = 0.0
        self._pairs = 0.0
        self._null = 0.0
        self.frame_values = []

    def accumulate(self, snapshot) -> "SpeciesDemixing":
        """Add one frame (same L as the earlier ones); returns ``self``.

        Parameters
        ----------
        snapshot : Snapshot
            Any object with ``positions`` (N, 2), ``velocities``, ``species`` (N,) and box side ``L``.
        """
        x, _, species, L = check_snapshot(snapshot)
        if len(x) < 2:
            raise ValueError("snapshot needs at least 2 particles")
        if not self.r_shell < 0.5 * L:
            raise ValueError(f"r_shell must be in (0, L/2 = {0.5 * L:g}), got {self.r_shell!r}")
        if self.L is None:
            self.L = L
        elif abs(L - self.L) > 1e-9 * self.L:
            raise ValueError(f"frame has L = {L:g}; earlier frames had L = {self.L:g}")
        n = len(x)
        sp = np.asarray(species)
        same, pairs = _shell_pairs(x, sp, L, self.r_shell)
        if pairs == 0:
            raise ValueError(f"no pair of particles closer than r_shell = {self.r_shell:g}")
        counts = np.unique(sp, return_counts=True)[1].astype(np.float64)
        f0 = float(np.sum(counts * (counts - 1.0)) / (n * (n - 1.0)))
        self._same += same
        self._pairs += pairs
        self._null += f0 * pairs
        self.n_frames += 1
        self.frame_values.append((same / pairs - f0) / (1.0 - f0) if f0 < 1.0 else float("nan"))
        return self

    # ---- state (to continue across a sweep's batch checkpoint)
    def state_dict(self) -> dict:
        """The accumulated sums and per-frame values as numpy arrays (for :meth:`from_state_dict`)."""
        return {"r_shell": np.float64(self.r_shell), "L": np.float64(np.nan if self.L is None else self.L),
                "n_frames": np.int64(self.n_frames), "same": np.float64(self._same),
                "pairs": np.float64(self._pairs), "null": np.float64(self._null),
                "frame_values": np.asarray(self.frame_values, dtype=np.float64)}

    @classmethod
    def from_state_dict(cls, state) -> "SpeciesDemixing":
        """The accumulator whose state :meth:`state_dict` returned.

        Parameters
        ----------
        state : Mapping
            A dict from :meth:`state_dict` (or an ``npz`` holding its entries).

        Returns
        -------
        SpeciesDemixing
        """
        d = cls(float(state["r_shell"]))
        if int(state["n_frames"]):
            d.L, d.n_frames = float(state["L"]), int(state["n_frames"])
            d._same, d._pairs, d._null = float(state["same"]), float(state["pairs"]), float(state["null"])
            d.frame_values = [float(v) for v in np.atleast_1d(state["frame_values"])]
        return d

    def as_fields(self, prefix: str = "species_demixing") -> dict:
        """The results as plain floats for a sweep point file: ``{prefix}`` (psi over all frames),
        ``{prefix}_error`` (the block error over blocks of 5 frames, None with fewer than 10 frames),
        ``{prefix}_shell`` (r_shell) and ``{prefix}_frames``; value and error None (frames 0) without a
        frame.

        Parameters
        ----------
        prefix : str, default "species_demixing"
            Name of the main field; the others append ``_error``, ``_shell``, ``_frames``.

        Returns
        -------
        dict
        """
        val = None if self.n_frames == 0 or not math.isfinite(self.demixing) else float(self.demixing)
        return {prefix: val, f"{prefix}_error": self.block_error(5),
                f"{prefix}_shell": float(self.r_shell), f"{prefix}_frames": int(self.n_frames)}

    def _check(self):
        if self.n_frames == 0:
            raise ValueError("no frame accumulated yet")

    @property
    def same_fraction(self) -> float:
        """f: the fraction of neighbour pairs of equal species, over all frames."""
        self._check()
        return self._same / self._pairs

    @property
    def random_fraction(self) -> float:
        """f_0: the same fraction expected for species assigned at random (pair-weighted over frames)."""
        self._check()
        return self._null / self._pairs

    @property
    def demixing(self) -> float:
        """psi = (f - f_0) / (1 - f_0) over all frames (NaN with a single species)."""
        f0 = self.random_fraction
        return (self.same_fraction - f0) / (1.0 - f0) if f0 < 1.0 else float("nan")

    @property
    def pairs(self) -> int:
        """Neighbour pairs counted, over all frames."""
        self._check()
        return int(self._pairs)

    def block_error(self, block: int = 10) -> float | None:
        """Standard error of psi from the means of consecutive blocks of frames: it counts the frames'
        correlation in time.

        Parameters
        ----------
        block : int, default 10
            Frames a block; None is returned with fewer than two whole blocks.
        """
        v = np.asarray(self.frame_values, dtype=np.float64)
        means = [v[i:i + block].mean() for i in range(0, len(v) - block + 1, block)]
        return float(np.std(means, ddof=1) / math.sqrt(len(means))) if len(means) > 1 else None


#: The cell offsets that pair each cell with itself and with half of its 8 neighbours.
_HALF_OFFSETS = ((0, 0), (1, 0), (-1, 1), (0, 1), (1, 1))


def _shell_pairs(x: np.ndarray, species: np.ndarray, L: float, r_shell: float) -> tuple[int, int]:
    """(equal-species pairs, pairs) among the unordered pairs closer than r_shell, minimum image."""
    n = len(x)
    rc2 = r_shell * r_shell
    nc = int(L // r_shell)
    if nc < 3:                                  # brute force in row blocks
        same = pairs = 0
        for a, b, near, _ in pair_blocks(x, L, r_shell):
            pairs += int(near.sum())
            same += int((near & (species[a:b, None] == species[None, :])).sum())
        return same, pairs
    c = np.minimum((x / (L / nc)).astype(np.int64), nc - 1)
    cell = c[:, 1] * nc + c[:, 0]
    order = np.argsort(cell, kind="stable")
    xs, ss = x[order], species[order]
    counts = np.bincount(cell, minlength=nc * nc)
    start = np.cumsum(counts) - counts
    gy, gx = np.divmod(cell[order], nc)
    idx = np.arange(n)
    same = pairs = 0
    for ox, oy in _HALF_OFFSETS:                # each particle against the members of one cell
        nb = ((gy + oy) % nc) * nc + (gx + ox) % nc
        k = counts[nb]
        ii = np.repeat(idx, k)
        jj = np.repeat(start[nb] - (np.cumsum(k) - k), k) + np.arange(int(k.sum()))
        if ox == 0 and oy == 0:                 # a cell with itself: each unordered pair once
            keep = jj > ii
            ii, jj = ii[keep], jj[keep]
        d = xs[ii] - xs[jj]
        d -= L * np.round(d / L)
        near = np.einsum("ij,ij->i", d, d) < rc2
        pairs += int(near.sum())
        same += int((ss[ii[near]] == ss[jj[near]]).sum())
    return same, pairs


def species_demixing(snapshots, r_shell: float = 1.5) -> SpeciesDemixing:
    """:class:`SpeciesDemixing` accumulated over an iterable of snapshots of one run (at least one).

    Parameters
    ----------
    snapshots : iterable of Snapshot
        Frames of one run (same L).
    r_shell : float, default 1.5
        Neighbour distance, in sigma, in (0, L/2).

    Returns
    -------
    SpeciesDemixing
    """
    d = SpeciesDemixing(r_shell)
    for s in snapshots:
        d.accumulate(s)
    if d.n_frames == 0:
        raise ValueError("snapshots must contain at least one snapshot")
    return d
