"""Figures 4-6 of the reproduction from the result files of run_paper_points.py (no GPU needed).

    python media/reproduction/make_figures.py RESULTS_DIR [--tag ax1] [--out media/reproduction]
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
from warplane import analysis, render  # noqa: E402


def correlation_from_file(path):
    """The VelocityCorrelation of a correlation_<tag>.npz of run_paper_points.py."""
    d = np.load(path)
    return analysis.VelocityCorrelation.from_map(d["map"], float(d["dx"]))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("results")
    ap.add_argument("--tag", default="ax1")
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)))
    a = ap.parse_args(argv)
    b = np.load(os.path.join(a.results, f"stage_b_{a.tag}.npz"))
    t = b["time"]
    late = t >= 0.5 * (t[0] + t[-1])
    phi = b["phi_t"][late].mean(axis=0)
    labels = [lab if lab in ("no-flow", "jammed") else "flow" for lab in b["phase"]]
    fig = render.figure_phase_diagram(b["V0"], b["friction_ratio"], phi, labels,
                                      title=f"L = 80, t = {t[-1]:g}, {a.tag.replace('ax', 'a_x = ')}")
    render.save_figure(fig, os.path.join(a.out, f"fig4_{a.tag}.png"))
    pts = list(zip(b["V0"], b["friction_ratio"]))
    i5, i1 = pts.index((5.0, 0.5)), pts.index((5.0, 1.0))
    fig = render.figure_order_parameter(t, np.stack([b["phi_t"][:, i5], b["phi_t"][:, i1]]),
                                        labels=[r"$V_0 = 5$, $a_y/a_x = 0.5$", r"$V_0 = 5$, $a_y/a_x = 1$"])
    render.save_figure(fig, os.path.join(a.out, f"fig5_{a.tag}.png"))
    corr = correlation_from_file(os.path.join(a.results, f"correlation_{a.tag}.npz"))
    fig = render.figure_correlation(corr, title=r"$a_y/a_x = 0$, $V_0 = 4$, L = 80")
    render.save_figure(fig, os.path.join(a.out, f"fig6_{a.tag}.png"))
    print(f"x_c = {corr.first_zero_x:.2f}, y_c = {corr.first_zero_y:.2f}")


if __name__ == "__main__":
    main()
