"""The energy balance, the transverse coherence and the species demixing by phase, over the L = 80
diagram, from stored sweep point files.

    python media/reproduction/diagram_by_phase.py [RESULT_DIR ...] [--json OUT.json]
        [--points-json RUNS.json] [--output media/reproduction/diagram_by_phase.png]

RESULT_DIR: sweep directories; default: those of ``results/diagram_t10000`` (V0 = 1-10, 64 points x
seeds 0, 1, each seed one initial condition for all points), ``results/diagram_pp_t10000`` (seeds 2, 3,
each point its own initial condition) and ``results/diagram_gas_t10000`` (V0 = 12.5-20, 24 points) that
exist. Point files store the energy balance (sweeps since it was added) or the window means it follows
from (older ones: ``warplane.analysis.energy_balance_from_means``; counted as "derived"); kappa and psi
where the sweep took their frames. Prints, per phase label (the classifier's,
``warplane.analysis.classify_phase``), the number of runs and the mean and spread over runs of: W'/N
(work of the drive), Q'_hk/N (housekeeping heat) and Q'_ex/N (excess heat, its x and y parts), the
shares Q'_hk / W' and Q'_ex / W' (runs with W'/N > 1e-3), Q'_ex,y / Q'_ex, the energy drift, kappa, psi
(where the sweep ran with ``demixing_every``), Phi, u_d/V0, T_x, T_y (the Discussion's eq. ene per
particle, window 5000 <= t <= 10^4). The figure: left, the heat shares of the work by phase (mean over
runs, bars the run-to-run spread); middle, kappa against V0 at each a_y/a_x (runs as dots in their
phase's colour, the line through the per-point mean); right, psi the same way (runs that stored it).
"""

import argparse
import collections
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from warplane.analysis import stored_energy_balance  # noqa: E402
from warplane.sweep import point_phase  # noqa: E402
from stored import load_points  # noqa: E402

HERE = Path(__file__).resolve().parent
DEFAULT_DIRS = [HERE / "results" / "diagram_t10000", HERE / "results" / "diagram_pp_t10000",
                HERE / "results" / "diagram_gas_t10000"]
#: Runs with W'/N below this have no heat shares (no-flow: W' ~ 0 within its noise).
WORK_MIN = 1e-3
PHASE_ORDER = ("no-flow", "lane", "turbulence", "gas", "jammed")
COLOURS = {"no-flow": "#969696", "jammed": "#d62728", "lane": "#08306b", "gas": "#fd8d3c", "turbulence": "#31a354"}
#: The fields per run and phase, with their column labels in the printed table and as docs/reproduction.md
#: shows it (None: left out there).
LABELS = {"work_rate": ("W'/N",) * 2, "housekeeping_rate": ("Q'_hk/N",) * 2, "excess_rate": ("Q'_ex/N",) * 2,
          "excess_rate_x": ("Q'_ex,x/N",) * 2, "excess_rate_y": ("Q'_ex,y/N",) * 2,
          "housekeeping_share": ("Q'_hk/W'",) * 2, "excess_share": ("Q'_ex/W'",) * 2,
          "excess_share_y": ("Q'_ex,y/Q'_ex",) * 2, "energy_drift": ("drift/N", None),
          "transverse_coherence": ("kappa", "κ"), "species_demixing": ("psi", "ψ"), "order_parameter": ("Phi", "Φ"),
          "u_over_V0": ("u_d/V0",) * 2, "temperature_x": ("T_x",) * 2, "temperature_y": ("T_y",) * 2}
FIELDS = tuple(LABELS)


def collect(dirs) -> list[dict]:
    """Every run with the energy balance stored or derivable from its stored window means (others are
    skipped and counted); ``energy_derived`` marks the derived ones."""
    runs, skipped = [], 0
    for d in dirs:
        for r in load_points(d):
            r = dict(r)
            # the gas-like criterion (a disordered flow with psi < GAS_DEMIXING_MAX); runs without psi keep theirs
            r["phase"] = point_phase(r)
            try:
                balance, r["energy_derived"] = stored_energy_balance(r)
            except ValueError:
                skipped += 1
                continue
            r.update(balance)
            r["u_over_V0"] = r["drift_velocity"] / r["V0"] if r["V0"] else float("nan")
            flowing = r["work_rate"] > WORK_MIN
            r["housekeeping_share"] = r["housekeeping_rate"] / r["work_rate"] if flowing else None
            r["excess_share"] = r["excess_rate"] / r["work_rate"] if flowing else None
            runs.append(r)
    if not runs:
        raise ValueError("no point files with the energy balance or its window means in "
                         f"{[str(d) for d in dirs]}")
    if skipped:
        print(f"({skipped} point files without the energy balance or the means it follows from skipped)")
    derived = sum(1 for r in runs if r.get("energy_derived"))
    if derived:
        print(f"({derived} of {len(runs)} runs: energy balance derived from the stored T_x, T_y and u_d)")
    return runs


def by_phase(runs: list[dict]) -> dict:
    """phase -> {"runs": n, field: [mean, standard deviation over runs]} (None where no run has it)."""
    groups = collections.defaultdict(list)
    for r in runs:
        groups[r["phase"]].append(r)
    out = {}
    for ph in [p for p in PHASE_ORDER if p in groups] + sorted(set(groups) - set(PHASE_ORDER)):
        rs = groups[ph]
        row = {"runs": len(rs), "points": len({(r["V0"], r["friction_ratio"]) for r in rs}),
               "energy_derived": sum(1 for r in rs if r.get("energy_derived"))}
        for f in FIELDS:
            v = np.array([r[f] for r in rs if r.get(f) is not None], dtype=float)
            v = v[np.isfinite(v)]
            row[f] = [float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0] if len(v) else None
        out[ph] = row
    return out


_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _num(x: float, digits: int) -> str:
    """``x`` to ``digits`` significant figures, small or large ones as a·10ⁿ (docs/reproduction.md's style)."""
    if x == 0 or 1e-3 <= abs(x) < 1e4:
        return f"{x:.{digits}g}".replace("-", "−")
    e = int(np.floor(np.log10(abs(x))))
    return f"{x / 10 ** e:.{digits}g}".replace("-", "−") + "·10" + str(e).translate(_SUP)


def table(stats: dict, doc: bool = False) -> str:
    """The per-phase table (mean ± standard deviation over runs); ``doc``: as docs/reproduction.md shows it
    (its labels and number style, no energy drift)."""
    fields = [f for f in FIELDS if LABELS[f][doc] is not None]
    head = "| phase | runs (points) | " + " | ".join(LABELS[f][doc] for f in fields) + " |"
    lines = [head, "|" + "|".join(["---"] * (len(fields) + 2)) + "|"]
    for ph, row in stats.items():
        cells = [ph, f"{row['runs']} ({row['points']})"]
        for f in fields:
            m = row[f]
            cells.append("–" if m is None else
                         f"{_num(m[0], 3)} ± {_num(m[1], 2)}" if doc else f"{m[0]:.3g} ± {m[1]:.2g}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(runs: list[dict], stats: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b, c) = plt.subplots(1, 3, figsize=(17, 4.6))
    phases = [ph for ph in stats if any(r["phase"] == ph and r["work_rate"] > WORK_MIN for r in runs)]
    w = 0.25
    for k, (f, name) in enumerate((("housekeeping_rate", "Q'_hk / W'"), ("excess_rate_x", "Q'_ex,x / W'"),
                                   ("excess_rate_y", "Q'_ex,y / W'"))):
        means, errs = [], []
        for ph in phases:
            ratios = np.array([r[f] / r["work_rate"] for r in runs if r["phase"] == ph and r["work_rate"] > WORK_MIN])
            means.append(ratios.mean() if len(ratios) else np.nan)
            errs.append(ratios.std(ddof=1) if len(ratios) > 1 else 0.0)
        a.bar(np.arange(len(phases)) + (k - 1) * w, means, w, yerr=errs, capsize=3, label=name)
    a.set_xticks(np.arange(len(phases)))
    a.set_xticklabels([f"{ph}\n({sum(1 for r in runs if r['phase'] == ph and r['work_rate'] > WORK_MIN)} runs)"
                       for ph in phases])
    a.set_ylabel(f"share of the drive's work W' (runs with W'/N > {WORK_MIN:g})")
    a.set_title("energy balance by phase (eq. ene, 5000 <= t <= 10^4)")
    a.legend(frameon=False)
    ratios = sorted({r["friction_ratio"] for r in runs})
    cmap = plt.get_cmap("viridis")
    for ax, f, name in ((b, "transverse_coherence", "transverse coherence kappa (2 sigma cells)"),
                        (c, "species_demixing", "species demixing psi (r < 1.5 sigma)")):
        for i, ar in enumerate(ratios):
            rs = [r for r in runs if r["friction_ratio"] == ar and r.get(f) is not None]
            v0s = sorted({r["V0"] for r in rs})
            mean = [np.mean([r[f] for r in rs if r["V0"] == v]) for v in v0s]
            ax.plot(v0s, mean, "-", color=cmap(i / max(1, len(ratios) - 1)), lw=1, label=f"{ar:g}")
            for r in rs:
                ax.plot(r["V0"], r[f], "o", ms=3.5, color=COLOURS.get(r["phase"], "k"))
        if not any(r.get(f) is not None for r in runs):
            ax.text(0.5, 0.5, f"no run with {f} stored", transform=ax.transAxes, ha="center", va="center")
        for ph, col in COLOURS.items():
            ax.plot([], [], "o", color=col, label=ph)
        ax.set_xlabel("V0")
        ax.set_ylabel(name)
        ax.set_title(f"{name.split(' (')[0].split()[-1]} over the L = 80 diagram (lines: a_y/a_x, mean over seeds)",
                     fontsize=9)
        ax.legend(fontsize=7, ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="*")
    ap.add_argument("--json", default=None, help="the per-phase table as JSON")
    ap.add_argument("--points-json", default=None,
                    help="every run's energy balance (key, phase, the fields, energy_derived) as JSON")
    ap.add_argument("--output", default=str(HERE / "diagram_by_phase.png"))
    ap.add_argument("--doc-table", action="store_true",
                    help="print the table as docs/reproduction.md shows it instead of the full one")
    a = ap.parse_args(argv)
    dirs = [Path(d) for d in a.dirs] or [d for d in DEFAULT_DIRS if d.exists()]
    runs = collect(dirs)
    stats = by_phase(runs)
    print(table(stats, doc=a.doc_table))
    if a.json:
        Path(a.json).write_text(json.dumps(stats, indent=1))
    if a.points_json:
        keep = ("key", "V0", "friction_ratio", "seed", "phase", "flow_stopped_at", "energy_derived") + FIELDS
        Path(a.points_json).write_text(json.dumps([{k: r.get(k) for k in keep} for r in runs], indent=0))
    if a.output:
        plot(runs, stats, a.output)
        print(f"wrote {a.output}")


if __name__ == "__main__":
    main()
