"""Figures of the a_x sweeps from sweep (or packed, see pack_sweep.py) folders.

    python media/reproduction/make_sweep_figures.py onset DIR --output onset_ax_t2000.png
    python media/reproduction/make_sweep_figures.py series DIR --output fig2_point_ax_t10000.png

``onset``: at one a_y/a_x, the fraction of seeds that flow at the end of the run (phase lane, gas or
turbulence: ``warplane.analysis.classify_features``, a run that jammed in the window counts as not
flowing) and the seed-mean Phi against V0, one curve per a_x; prints the onset V0, where the fraction
first reaches 1/2 (linear between grid points).
``series``: Phi(t) and u_d(t) / V0 of every point of DIR (from its series), one panel row per a_x.
"""

import argparse
import os
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from warplane.analysis import FLOWING_PHASES as FLOWING  # noqa: E402
from warplane.render import save_figure  # noqa: E402
from stored import load_points  # noqa: E402


def onset_table(results) -> dict:
    """{a_x: {"V0": [...], "flowing": [fraction of seeds], "phi": [seed mean], "seeds": [n], "onset": V0}}
    for results at a single a_y/a_x and L; onset is NaN when no V0 reaches 1/2, and the smallest V0
    (with ``"onset_bound": True``) when the first already does."""
    if len({(r["friction_ratio"], r["L"]) for r in results}) != 1:
        raise ValueError("onset: the points must share one a_y/a_x and one L")
    by = defaultdict(list)
    for r in results:
        by[(r["ax"], r["V0"])].append(r)
    out = {}
    for ax in sorted({k[0] for k in by}):
        v0s = sorted(v for a, v in by if a == ax)
        frac = [np.mean([r["phase"] in FLOWING for r in by[(ax, v)]]) for v in v0s]
        phi = [np.mean([r["order_parameter"] for r in by[(ax, v)]]) for v in v0s]
        onset, bound = float("nan"), False
        for i, f in enumerate(frac):
            if f >= 0.5:
                if i == 0:
                    onset, bound = v0s[0], True
                else:
                    f0 = frac[i - 1]
                    onset = v0s[i - 1] + (0.5 - f0) / (f - f0) * (v0s[i] - v0s[i - 1])
                break
        out[ax] = {"V0": v0s, "flowing": frac, "phi": phi, "seeds": [len(by[(ax, v)]) for v in v0s],
                   "onset": float(onset), "onset_bound": bound}
    return out


def figure_onset(table, title=""):
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    for ax, row in table.items():
        lab = f"$a_x$ = {ax:g}"
        a1.plot(row["V0"], row["flowing"], "o-", label=lab)
        a2.plot(row["V0"], row["phi"], "o-", label=lab)
    a1.axhline(0.5, color="0.6", lw=0.8, ls=":")
    for a in (a1, a2):
        a.axvline(2.0, color="k", lw=0.8, ls="--")
        a.set_xlabel(r"$V_0$")
    a1.set_ylabel("fraction of seeds flowing at the end")
    a2.set_ylabel(r"$\Phi$ (seed mean)")
    a1.legend(fontsize=8)
    fig.suptitle(title or "flow onset against $a_x$ (dashed: the paper's $V_0$ = 2)", fontsize=10)
    return fig


def figure_series(folder: Path, results, title=""):
    import matplotlib.pyplot as plt

    data = np.load(folder / "series.npz") if (folder / "series.npz").is_file() else None
    axes_x = sorted({r["ax"] for r in results})
    fig, axs = plt.subplots(len(axes_x), 2, figsize=(10, 2.6 * len(axes_x)), squeeze=False, sharex=True,
                            constrained_layout=True)
    for row, ax in zip(axs, axes_x):
        for r in sorted((r for r in results if r["ax"] == ax), key=lambda r: r["seed"]):
            key = r["key"]
            if data is not None:
                t, phi, ud = (data[f"{key}__{n}"] for n in ("time", "order_parameter", "drift_velocity"))
            else:
                s = np.load(folder / "points" / f"{key}.npz")
                t, phi, ud = s["time"], s["order_parameter"], s["drift_velocity"]
            stop = r.get("flow_stopped_at")
            lab = f"seed {r['seed']}" + (f" (stops at t = {stop:g})" if stop else "")
            row[0].plot(t, phi, lw=0.6, label=lab)
            row[1].plot(t, ud / r["V0"], lw=0.6)
        row[0].set_ylabel(rf"$\Phi$, $a_x$ = {ax:g}")
        row[1].set_ylabel(rf"$u_d / V_0$, $a_x$ = {ax:g}")
        row[0].legend(fontsize=7, loc="upper right")
    for a in axs[-1]:
        a.set_xlabel("t")
    r0 = results[0]
    fig.suptitle(title or f"$V_0$ = {r0['V0']:g}, $a_y/a_x$ = {r0['friction_ratio']:g}, L = {r0['L']:g}",
                 fontsize=10)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=("onset", "series"))
    ap.add_argument("dir")
    ap.add_argument("--output", required=True)
    ap.add_argument("--title", default="")
    a = ap.parse_args(argv)
    folder = Path(a.dir)
    results = load_points(folder)
    if not results:
        raise SystemExit(f"{folder}: no point files")
    if a.kind == "onset":
        table = onset_table(results)
        print("a_x   onset V0   (fraction of seeds flowing at V0 = ...)")
        for ax, row in table.items():
            fr = ", ".join(f"{v:g}: {f:.2f}" for v, f in zip(row["V0"], row["flowing"]))
            on = ("<= " if row["onset_bound"] else "") + f"{row['onset']:.3g}"
            print(f"{ax:<5g} {on:>9}   ({fr})")
        fig = figure_onset(table, a.title)
    else:
        fig = figure_series(folder, results, a.title)
    print("wrote", save_figure(fig, a.output))


if __name__ == "__main__":
    main()
