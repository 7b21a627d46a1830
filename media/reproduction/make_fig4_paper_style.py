"""Fig. 4 in the paper's own style next to ours, from stored sweep results.

    python media/reproduction/make_fig4_paper_style.py [RESULT_DIR ...] [--ax 1] [--L 80]
        [--output media/reproduction/fig4_paper_style.png]

RESULT_DIR: sweep directories or stored folders (``points/*.json`` or ``points.json``, read by
``stored.load_points``); default: the t = 10^4 results at L = 80 (``diagram_t10000``,
``arrest_t10000/*``, ``fig2_point_ax_t10000``).  Only points with the given a_x and L and t_end =
10^4 are used; a trajectory stored twice (same V0, a_y/a_x, initial seed and precision: the arrest
sweeps repeat seeds 0-3 of the diagram and of the a_x sweep) counts once; a per_point sweep's points
are told apart by the seed that started them (``derived_seed``).

Left, the paper's style (its caption): one symbol per state point by the bin of the time-averaged Phi
(0-0.25, 0.25-0.5, 0.5-0.75, 0.75-1; Phi averaged over the seeds that flow), the non-flow symbols
when no seed flows (randomly mixed or jammed, the label most seeds got), and a red x over the
symbol where some but not all seeds jammed, with the count.  (The paper's glyphs are images that
its source does not carry; the shapes are warplane.render's.)  Right, ours: each point's share of
labels over its seeds (no-flow, jammed, lane, gas, turbulence-like), as a pie, the number of seeds
beside it.  Prints the per-point table.
"""

import argparse
import collections
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from warplane.analysis import PHASES  # noqa: E402
from warplane.render.figures import _BIN_STYLE, PHASE_MARKERS, PHI_BINS  # noqa: E402
from warplane.sweep import point_phase  # noqa: E402
from stored import load_points  # noqa: E402

HERE = Path(__file__).resolve().parent
DEFAULT_DIRS = [d for d in [HERE / "results" / "diagram_t10000", HERE / "results" / "diagram_pp_t10000",
                             HERE / "results" / "diagram_gas_t10000",
                             *sorted((HERE / "results" / "arrest_t10000").glob("arrest_*")),
                             HERE / "results" / "fig2_point_ax_t10000"] if d.exists()]
COLOURS = {"no-flow": "#ffffff", "jammed": "#d62728", "lane": "#08306b", "gas": "#fdae6b", "turbulence": "#74c476"}
NAMES = {"no-flow": "no flow", "jammed": "jammed", "lane": "lane", "gas": "gas-like", "turbulence": "turbulence-like"}


def collect(dirs, ax: float = 1.0, L: float = 80.0, t_end: float | None = 10000.0) -> list[dict]:
    """One row per (V0, a_y/a_x): seeds, labels, Phi of the flowing seeds."""
    seen, runs = set(), []
    for d in dirs:
        for r in load_points(d):
            if abs(r["ax"] - ax) > 1e-12 or abs(r["L"] - L) > 1e-9:
                continue
            if t_end is not None and abs(r.get("t_end", t_end) - t_end) > 1e-6:
                continue
            # the seed that started the run: per_point sweeps record it as derived_seed
            ident = (r["V0"], r["friction_ratio"], r.get("derived_seed", r["seed"]), r.get("precision"))
            if ident in seen:
                continue
            seen.add(ident)
            runs.append(r)
    if not runs:
        raise ValueError(f"no stored points with a_x = {ax:g}, L = {L:g} in {[str(d) for d in dirs]}")
    groups = collections.defaultdict(list)
    for r in runs:
        groups[(r["V0"], r["friction_ratio"])].append(r)
    rows = []
    for (V0, ratio), rs in sorted(groups.items()):
        # labels with the gas-like criterion (sweep.point_phase; runs without psi keep theirs)
        labels = collections.Counter(point_phase(r) for r in rs)
        flowing = [r["order_parameter"] for r in rs if r["phase"] not in ("no-flow", "jammed")]
        rows.append({"V0": V0, "friction_ratio": ratio, "n": len(rs), "labels": dict(labels),
                     "phi_flowing": float(np.mean(flowing)) if flowing else None,
                     "phi_all": float(np.mean([r["order_parameter"] for r in rs]))})
    return rows


def paper_symbol(row) -> tuple[str, int | None]:
    """('bin0'..'bin3' | 'no-flow' | 'jammed', number of jammed seeds to mark or None)."""
    lab = row["labels"]
    jammed = lab.get("jammed", 0)
    if row["phi_flowing"] is None:      # no seed flows: the majority's symbol, k/n where not all jammed
        return ("jammed" if jammed >= lab.get("no-flow", 0) else "no-flow"), (jammed if 0 < jammed < row["n"] else None)
    k = int(np.digitize(row["phi_flowing"], [b[1] for b in PHI_BINS[:-1]]))
    return f"bin{k}", (jammed or None)


def figure(rows, title: str = ""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Wedge

    V0s = sorted({r["V0"] for r in rows})
    ratios = sorted({r["friction_ratio"] for r in rows})
    xi = {v: i for i, v in enumerate(V0s)}
    yi = {v: j for j, v in enumerate(ratios)}
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.5, 4.3), layout="constrained")
    for r in rows:
        x, y = xi[r["V0"]], yi[r["friction_ratio"]]
        sym, jam = paper_symbol(r)
        st = _BIN_STYLE[int(sym[3])] if sym.startswith("bin") else PHASE_MARKERS[sym]
        if st["marker"] == "x":          # an unfilled marker: one colour
            a.scatter([x], [y], s=90, marker="x", color=st["facecolor"], linewidths=2.0, zorder=3)
        else:
            a.scatter([x], [y], s=70, marker=st["marker"], facecolors=st["facecolor"],
                      edgecolors=st["edgecolor"], linewidths=1.0, zorder=3)
        if jam:
            a.scatter([x], [y], s=120, marker="x", color="#d62728", linewidths=1.6, zorder=4)
            a.annotate(f"{jam}/{r['n']}", (x, y), xytext=(6, 5), textcoords="offset points", fontsize=6.5,
                       color="#d62728")
        # ours: the share of labels over the seeds
        start = 90.0
        for ph in PHASES:
            k = r["labels"].get(ph, 0)
            if not k:
                continue
            span = 360.0 * k / r["n"]
            b.add_patch(Wedge((x, y), 0.38, start, start + span, facecolor=COLOURS[ph], edgecolor="0.3", lw=0.5))
            start += span
        b.annotate(str(r["n"]), (x + 0.42, y - 0.42), fontsize=6, color="0.35")
    handles = [Line2D([], [], ls="", marker=s["marker"], markerfacecolor=s["facecolor"], markeredgecolor=s["edgecolor"],
                      markersize=7, label=rf"${lo:.2f} \leq \Phi < {hi:.2f}$")
               for (lo, hi), s in zip(PHI_BINS, _BIN_STYLE)]
    handles += [Line2D([], [], ls="", marker=PHASE_MARKERS["no-flow"]["marker"], markerfacecolor="none",
                       markeredgecolor=PHASE_MARKERS["no-flow"]["edgecolor"], markersize=7, label="no flow (mixed)"),
                Line2D([], [], ls="", marker="x", color="#d62728", markersize=7, mew=1.6,
                       label="jammed (k/n: k of n seeds)")]
    a.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    b.legend(handles=[Patch(facecolor=COLOURS[p], edgecolor="0.3", label=NAMES[p]) for p in PHASES],
             fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    for ax_, name in ((a, "paper's style: bins of the time-averaged Φ"), (b, "ours: share of labels over seeds")):
        ax_.set_xticks(range(len(V0s)), [f"{v:g}" for v in V0s])
        ax_.set_yticks(range(len(ratios)), [f"{v:g}" for v in ratios])
        ax_.set_xlim(-0.6, len(V0s) - 0.4)
        ax_.set_ylim(-0.6, len(ratios) - 0.4)
        ax_.set_aspect("equal")
        ax_.set_xlabel(r"$V_0$")
        ax_.set_ylabel(r"$a_y/a_x$")
        ax_.set_title(name, fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def print_table(rows):
    print("| V0 | a_y/a_x | seeds | labels | Φ (flowing seeds) | paper-style symbol |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        lab = ", ".join(f"{NAMES[p]} {r['labels'][p]}" for p in PHASES if p in r["labels"])
        sym, jam = paper_symbol(r)
        if sym.startswith("bin"):
            lo, hi = PHI_BINS[int(sym[3])]
            sym = f"Φ in {lo:.2f}-{hi:.2f}"
        sym += f", x ({jam} jammed)" if jam else ""
        phi = "–" if r["phi_flowing"] is None else f"{r['phi_flowing']:.3f}"
        print(f"| {r['V0']:g} | {r['friction_ratio']:g} | {r['n']} | {lab} | {phi} | {sym} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="*", help="result folders (default: the stored t = 10^4 L = 80 ones)")
    ap.add_argument("--ax", type=float, default=1.0)
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--t-end", type=float, default=10000.0, help="only runs of this length (0: any)")
    ap.add_argument("--output", default=str(HERE / "fig4_paper_style.png"))
    ap.add_argument("--dpi", type=int, default=110)
    a = ap.parse_args(argv)
    dirs = [Path(d) for d in a.dirs] or DEFAULT_DIRS
    rows = collect(dirs, a.ax, a.L, a.t_end or None)
    print_table(rows)
    n = collections.Counter(r["n"] for r in rows)
    fig = figure(rows, title=f"L = {a.L:g}, $a_x$ = {a.ax:g}, t = {a.t_end:g}: {sum(r['n'] for r in rows)} runs "
                             f"(seeds per point: {', '.join(f'{k} at {v}' for k, v in sorted(n.items()))})")
    fig.savefig(a.output, dpi=a.dpi)
    print(f"wrote {a.output} ({os.path.getsize(a.output) / 1e3:.0f} kB)")
    return rows


if __name__ == "__main__":
    main()
