"""The phase diagram of a sweep directory: ``phase_diagram.csv`` (seeds averaged) and Fig. 4, from the
stored point files (:mod:`warplane.sweep.store`) and their phases (:mod:`warplane.sweep.results`)."""

from __future__ import annotations

import warnings
from pathlib import Path

from .config import CONFIG_FILE, CSV_FILE, FIGURE_FILE, POINTS_DIR, SweepConfig
from .results import CSV_COLUMNS, aggregate_seeds, figure_phase
from .store import _load_points

__all__ = ["read_phase_csv", "write_phase_diagram"]


def read_phase_csv(path: str | Path) -> list[dict]:
    """phase_diagram.csv as a list of dicts (numbers as float / int, ``seed`` and ``phases`` as text).

    Deprecated (no caller in warplane; a DeprecationWarning says so): read the CSV with :mod:`csv`,
    or use :func:`aggregate_seeds` of :func:`~warplane.sweep.load_results`."""
    import csv

    warnings.warn("warplane.sweep.read_phase_csv is deprecated and will be removed: read phase_diagram.csv with "
                  "the csv module, or use aggregate_seeds(load_results(DIR))", DeprecationWarning, stacklevel=2)

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in ("V0", "friction_ratio", "ax", "L", "order_parameter", "order_parameter_y", "drift_velocity"):
            r[k] = float(r[k])
        r["n_seeds"] = int(r["n_seeds"])
    return rows


def write_phase_diagram(out_dir: str | Path, output: str | Path | None = None, title: str | None = None) -> dict:
    """``DIR/phase_diagram.csv`` (one row per state point, seeds averaged, see :func:`aggregate_seeds`)
    and Fig. 4 (:func:`warplane.render.figure_phase_diagram`: Phi in four bins, own markers for no-flow
    and jammed) as PNG or PDF (default ``DIR/phase_diagram.png``; one file per (L, a_x) when the sweep
    has several, named ``<stem>_L=<L>_ax=<ax><suffix>``).  Returns {"csv", "figures", "points",
    "rows", "expected"}."""
    import csv

    from ..io.atomic import atomic_write
    from ..render import figure_phase_diagram, save_figure

    out = Path(out_dir)
    results, failures = _load_points(out)       # each file read once: one warning per unusable file
    if failures:
        warnings.warn(f"{len(failures)} state point(s) failed and are left out of the phase diagram: "
                      + "; ".join(f"{r['key']}: {r['error']}" for r in failures[:3])
                      + (" ..." if len(failures) > 3 else ""), RuntimeWarning, stacklevel=2)
    if not results:
        raise ValueError(f"{str(out)!r} has no finished state points yet ({POINTS_DIR}/*.json)")
    output = Path(output) if output is not None else out / FIGURE_FILE
    if output.suffix.lower() not in (".png", ".pdf"):
        raise ValueError(f"--output must end in .png or .pdf, got {str(output)!r}")
    rows = aggregate_seeds(results)
    with atomic_write(out / CSV_FILE, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow([repr(r[k]) if isinstance(r[k], float) else str(r[k]) for k in CSV_COLUMNS])
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["L"], r["ax"]), []).append(r)
    figures = []
    for (L, ax), rs in groups.items():
        path = output if len(groups) == 1 else output.with_name(f"{output.stem}_L={L!r}_ax={ax!r}{output.suffix}")
        seeds = max(r["n_seeds"] for r in rs)
        label = title or (f"L = {L:g}, $a_x$ = {ax:g}" + (f", mean of {seeds} seeds" if seeds > 1 else ""))
        fig = figure_phase_diagram([r["V0"] for r in rs], [r["friction_ratio"] for r in rs],
                                   [r["order_parameter"] for r in rs],
                                   phase=[figure_phase(r["phase"]) for r in rs], title=label)
        figures.append(save_figure(fig, path))
    expected = None
    if (out / CONFIG_FILE).is_file():
        expected = len(SweepConfig.load(out / CONFIG_FILE).points()) - len(failures)   # failed: not drawn
    return {"csv": out / CSV_FILE, "figures": figures, "points": len(results), "failed": len(failures),
            "rows": len(rows),
            "expected": expected, "max_seeds": max(r["n_seeds"] for r in rows)}
