"""Draw the tables of docs/performance.md from benchmarks/results.csv.

    python benchmarks/performance_tables.py           # rewrite the generated blocks of docs/performance.md
    python benchmarks/performance_tables.py --check   # exit 1 if the page differs from what the file gives

The page's generated blocks sit between ``<!-- generated: NAME ... -->`` and ``<!-- end generated: NAME -->``;
everything outside them is prose and is left alone. Which rows a block draws:

* ``current``  rows whose ``tables`` column names ``current``, grouped by device;
* ``scaling``  rows whose ``tables`` column names ``scaling``;
* ``diagram``  every row of case ``diagram_t10000``;
* ``profile``  every row of case ``profile`` (what a kernel's time is bound by);
* ``levers``   every row of case ``lever`` (``variant`` the lever, ``note`` "verdict: why",
  ``baseline_value`` before, ``value`` after);
* ``live``     every row of case ``live`` (the live explorer's frames: stepping, drawing, playing).
* ``plan``     every row of case ``plan`` (the step path's plan: N, replicas, path, us_per_step).

Columns of the file: see ``COLUMNS`` and docs/performance.md ("The results file").
"""

import argparse
import csv
import math
import os
import re
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
RESULTS = os.path.join(ROOT, "benchmarks", "results.csv")
PAGE = os.path.join(ROOT, "docs", "performance.md")
COLUMNS = ["date", "commit", "device", "case", "N", "replicas", "path", "precision", "metric", "value", "unit",
           "baseline", "baseline_value", "variant", "tables", "command", "source", "note"]
BLOCKS = ("current", "scaling", "diagram", "profile", "levers", "plan", "live")
DEVICE_ORDER = ("NVIDIA H100", "NVIDIA H200", "CPU")
BEGIN = "<!-- generated: {name} (python benchmarks/performance_tables.py; edit benchmarks/results.csv, not this block) -->"
END = "<!-- end generated: {name} -->"


def load(path=RESULTS):
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames != COLUMNS:
            raise ValueError(f"{path}: columns must be {COLUMNS}, got {reader.fieldnames}")
        rows = list(reader)
    for i, r in enumerate(rows, 2):
        float(r["value"])  # every value is a number
        if not (r["date"] and r["device"] and r["case"] and r["metric"] and r["source"]):
            raise ValueError(f"{path}:{i}: date, device, case, metric and source are required")
    return rows


def _num(x, digits=3):
    """A figure as the page prints it: 3 significant digits, no exponent below 10^6."""
    x = float(x)
    if x == 0:
        return "0"
    if abs(x) >= 1e6:
        m, e = f"{x:.{digits - 1}e}".split("e")
        return f"{m}e{int(e)}"
    if abs(x) >= 10 ** digits:
        return f"{round(x, digits - 1 - int(math.floor(math.log10(abs(x))))):,.0f}"
    out = f"{x:#.{digits}g}"  # 3.50, not 3.5: the digits measured
    return out.rstrip(".") if "e" not in out else out


def _range(values, fmt=_num):
    lo, hi = min(values), max(values)
    a, b = fmt(lo), fmt(hi)
    return a if a == b else f"{a}–{b}"


def _device_key(device):
    for i, d in enumerate(DEVICE_ORDER):
        if device.startswith(d):
            return (i, device)
    return (len(DEVICE_ORDER), device)


def _short(device):
    """"NVIDIA H100 80GB HBM3" -> "H100", "CPU, 2-core AMD EPYC VM" -> "2-core AMD EPYC" (narrow tables)."""
    m = re.match(r"NVIDIA (H\d+)", device)
    if m:
        return m.group(1)
    return device.replace("CPU, ", "").replace(" VM", "").replace(" @ 2.00 GHz", "")


def _system(r):
    n, R = int(r["N"]), int(r["replicas"])
    return f"{R} × {n}"


def _steps(rows):
    """µs/step (the range over the rows), and steps/s and particle-steps/s of the best of them."""
    us = [float(r["value"]) for r in rows]
    n_all = int(rows[0]["N"]) * int(rows[0]["replicas"])
    return _range(us), _num(1e6 / min(us)), _num(n_all * 1e6 / min(us))


def _baseline(rows):
    vals = [float(r["baseline_value"]) for r in rows if r["baseline_value"]]
    return f"{_range(vals)} µs" if vals else "–"


def _group(rows, key):
    out = {}
    for r in rows:
        out.setdefault(key(r), []).append(r)
    return out


def block_current(rows):
    sel = [r for r in rows if "current" in r["tables"].split()]
    lines = []
    for device, drows in sorted(_group(sel, lambda r: r["device"]).items(), key=lambda kv: _device_key(kv[0])):
        dates = sorted({r["date"] for r in drows})
        lines += [f"**{device}** ({', '.join(dates)})", ""]
        steps = [r for r in drows if r["case"] in ("single", "ensemble") and r["metric"] == "us_per_step"]
        if steps:
            lines += ["| replicas × N | step path | precision | µs/step | steps/s | particle-steps/s | naive Warp step (same run) |",
                      "|---|---|---|---:|---:|---:|---:|"]
            groups = _group(steps, lambda r: (int(r["replicas"]), r["path"], r["precision"], int(r["N"])))
            for (R, path, prec, n), g in sorted(groups.items()):
                us, st, ps = _steps(g)
                lines.append(f"| {_system(g[0])} | {path} | {prec} | {us} | {st} | {ps} | {_baseline(g)} |")
            lines.append("")
        other = [r for r in drows if r not in steps]
        if other:
            lines += ["| measurement | value | baseline (same run) |", "|---|---:|---|"]
            for r in sorted(other, key=lambda r: (r["case"], r["metric"])):
                if r["case"] == "diagram_t10000":
                    what = f"the 64-point t = 10^4 phase diagram ({r['replicas']} × {r['N']}, 10^7 steps), wall time"
                    lines.append(f"| {what} | {_num(r['value'])} s | – |")
                elif r["metric"] == "ratio_to_lammps":
                    lines.append(f"| warplane / LAMMPS step time, median over interleaved rounds, N = {r['N']}, {r['precision']} "
                                 f"| {float(r['value']):.2f} | LAMMPS serial |")
                elif r["case"] == "cpu_vs_lammps":
                    lines.append(f"| warplane step, median over those rounds | {_num(r['value'])} µs | LAMMPS {_num(r['baseline_value'])} µs |")
                else:
                    lines.append(f"| {r['case']} {r['metric']} | {_num(r['value'])} {r['unit']} | {r['baseline_value'] or '–'} |")
            lines.append("")
        cmds = []
        for r in sorted(drows, key=lambda r: (r["case"] not in ("single", "ensemble"), int(r["replicas"]), r["path"])):
            if r["command"] not in cmds:
                cmds.append(r["command"])
        lines += ["Commands:", ""] + [f"* `{c}`" for c in cmds] + [""]
    return "\n".join(lines).rstrip()


def block_scaling(rows):
    sel = [r for r in rows if "scaling" in r["tables"].split() and r["metric"] == "us_per_step"]
    lines = ["| device | date | N | step path | µs/step | particle-steps/s | naive Warp step (same run) | naive / warplane |",
             "|---|---|---:|---|---:|---:|---:|---:|"]
    for r in sorted(sel, key=lambda r: (_device_key(r["device"]), r["date"], int(r["N"]) * int(r["replicas"]))):
        us, _, ps = _steps([r])
        ratio = f"{float(r['baseline_value']) / float(r['value']):.1f}×" if r["baseline_value"] else "–"
        lines.append(f"| {r['device']} | {r['date']} | {int(r['N']) * int(r['replicas'])} | {r['path']} | {us} | {ps} "
                     f"| {_baseline([r])} | {ratio} |")
    return "\n".join(lines)


def block_diagram(rows):
    sel = [r for r in rows if r["case"] == "diagram_t10000"]
    lines = ["| date | device | step path | wall time | what changed / note |", "|---|---|---|---:|---|"]
    for r in sorted(sel, key=lambda r: (r["date"], -float(r["value"]))):
        what = "; ".join(x for x in (r["variant"], r["note"]) if x)
        lines.append(f"| {r['date']} | {_short(r['device'])} | {r['path']} | {_num(r['value'])} s | {what} |")
    return "\n".join(lines)


PROFILE_LABELS = {"us_per_step_under_profiler": "µs/step under the profiler", "issue_slots_busy": "issue slots busy",
                  "l1_hit_rate": "L1 hit rate", "l2_hit_rate": "L2 hit rate", "dram_throughput": "DRAM throughput",
                  "instructions_per_particle_step": "instructions a particle a step",
                  "engine_us_per_step": "the engine's step (graph path)", "step_kernel_us": "the step kernel alone",
                  "list_build_us": "one neighbour-list build", "builds_per_step": "list builds a step"}


#: The metrics of the step's parts (benchmarks/bench_step_parts.py): one table a call, a row per N and sort.
PART_METRICS = ("engine_us_per_step", "step_kernel_us", "list_build_us", "builds_per_step")


def block_profile(rows):
    sel = [r for r in rows if r["case"] == "profile" and r["metric"] not in PART_METRICS]
    parts = [r for r in rows if r["case"] == "profile" and r["metric"] in PART_METRICS]
    lines = []
    for (date, device, command, note, R, n), g in _group(
            sel, lambda r: (r["date"], r["device"], r["command"], r["note"], r["replicas"], r["N"])).items():
        lines += [f"{device}, {date}, {R} × {n}: `{command}`; {note}.", "",
                  "| measurement | value |", "|---|---:|"]
        lines += [f"| {PROFILE_LABELS.get(r['metric'], r['metric'])} | {r['value']} {r['unit'].replace('us', 'µs')}".rstrip() + " |"
                  for r in g]
        lines.append("")
    for (date, device, command, note), g in _group(parts, lambda r: (r["date"], r["device"], r["command"], r["note"])).items():
        lines += [f"{device}, {date}: `{command}`; {note}.", "",
                  "| N | sort | " + " | ".join(PROFILE_LABELS[m] for m in PART_METRICS) + " |",
                  "|---:|---|" + "---:|" * len(PART_METRICS)]
        for (n, variant), cells in _group(g, lambda r: (r["N"], r["variant"])).items():
            by = {r["metric"]: r for r in cells}
            vals = [f"{by[m]['value']} {by[m]['unit'].replace('us', 'µs')}".rstrip() if m in by else "–" for m in PART_METRICS]
            lines.append(f"| {n} | {variant} | " + " | ".join(vals) + " |")
        lines.append("")
    return "\n".join(lines).rstrip()


def _with_unit(value, metric):
    unit = {"us_per_step": " µs/step", "us_per_build": " µs a build", "particle_steps_per_s": " particle-steps/s",
            "ratio_to_lammps": " × LAMMPS"}.get(metric, "")
    return f"{value}{unit}"


def block_levers(rows):
    sel = [r for r in rows if r["case"] == "lever"]
    lines = ["| lever | verdict | before → after | measured on | why |", "|---|---|---|---|---|"]
    order = {"kept": 0, "dropped": 1}
    for r in sorted(sel, key=lambda r: (r["device"].startswith("CPU"), order.get(r["note"].split(":")[0].split()[0], 2), r["date"])):
        verdict, _, why = r["note"].partition(": ")
        change = f"{r['baseline_value']} → {_with_unit(r['value'], r['metric'])}"  # as stored
        lines.append(f"| {r['variant']} | {verdict} | {change} | {_short(r['device'])}, {_system(r)}, {r['date']} | {why} |")
    return "\n".join(lines)


def block_plan(rows):
    sel = [r for r in rows if r["case"] == "plan"]
    if not sel:
        return "No plan measurements in benchmarks/results.csv yet."
    paths = {}
    sorts = {}
    for r in sel:
        key = (r["device"], r["date"], r["commit"], int(r["N"]), int(r["replicas"]))
        if r["variant"].startswith("sort_every="):
            sorts.setdefault(key, {})[int(r["variant"].split("=")[1])] = float(r["value"])
        else:
            took = r["variant"].split(": ")[-1]
            if r["variant"].startswith("before the plan"):
                took += ", before the plan"
            paths.setdefault(key, {})[r["path"]] = (float(r["value"]), took)
    lines = ["| device | date | commit | N | replicas | graph µs/step | blocks µs/step | auto µs/step (path) | auto / fastest | particle-steps/s (auto) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for key in sorted(paths, key=lambda k: (_device_key(k[0]),) + k[1:]):
        device, date, commit, n, R = key
        p = paths[key]
        g, b = p.get("graph", (None, ""))[0], p.get("blocks", (None, ""))[0]
        auto, took = p.get("auto", (None, ""))
        fastest = min(v for v in (g, b) if v is not None)
        ratio = f"{auto / fastest:.3f}" if auto is not None else "-"
        shown = f"{_num(auto)} ({took})" if auto is not None else "-"
        ps = f"{R * n / (auto * 1e-6):.3g}" if auto is not None else "-"
        lines.append(f"| {_short(device)} | {date} | {commit} | {n} | {R} | {_num(g) if g else '-'} | {_num(b) if b else '-'} | "
                     f"{shown} | {ratio} | {ps} |")
    if sorts:
        ks = sorted({k for s in sorts.values() for k in s})
        lines += ["", "The spatial sort on the graph path (``sort_every``, measured before the neighbour rows were sorted by "
                  "tag; since then it changes no trajectory, and the plan sorts every 1000 steps from N = 102,400):", "",
                  "| device | date | commit | N | replicas | graph µs/step, unsorted | " + " | ".join(f"sort_every={k}" for k in ks) + " |",
                  "|---|---|---|---:|---:|---:|" + "---:|" * len(ks)]
        for key in sorted(sorts, key=lambda k: (_device_key(k[0]),) + k[1:]):
            device, date, commit, n, R = key
            g = paths.get(key, {}).get("graph", (None, ""))[0]
            lines.append(f"| {_short(device)} | {date} | {commit} | {n} | {R} | {_num(g) if g else '-'} | " +
                         " | ".join(_num(sorts[key][k]) if k in sorts[key] else "-" for k in ks) + " |")
    return "\n".join(lines)


def block_live(rows):
    sel = [r for r in rows if r["case"] == "live"]
    if not sel:
        return "No live-explorer measurements in benchmarks/results.csv yet."
    lines = ["| device | date | setting | stepping ms/frame | drawing ms/frame | frames/s playing | note |",
             "|---|---|---|---:|---:|---:|---|"]
    groups = _group(sel, lambda r: (r["device"], r["date"], r["variant"], r["source"]))
    for (device, date, variant, _), g in sorted(groups.items(), key=lambda kv: (_device_key(kv[0][0]),) + kv[0][1:]):
        m = {r["metric"]: r["value"] for r in g}
        lines.append(f"| {_short(device)} | {date} | {variant} | {_num(m.get('stepping_ms_per_frame'))} | "
                     f"{_num(m.get('drawing_ms_per_frame'))} | {_num(m.get('frames_per_s'))} | {g[0]['note']} |")
    return "\n".join(lines)


def render(rows):
    return {name: globals()[f"block_{name}"](rows) for name in BLOCKS}


def update(page, blocks):
    """The page with each generated block replaced by blocks[name]; every block must be there once."""
    for name, body in blocks.items():
        pat = re.compile(re.escape(BEGIN.format(name=name)) + r"\n.*?" + re.escape(END.format(name=name)), re.S)
        if len(pat.findall(page)) != 1:
            raise ValueError(f"docs/performance.md must hold the generated block {name!r} exactly once")
        page = pat.sub(lambda m: f"{BEGIN.format(name=name)}\n{body}\n{END.format(name=name)}", page)
    return page


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/performance.md is not what the file gives")
    ap.add_argument("--results", default=RESULTS)
    ap.add_argument("--page", default=PAGE)
    args = ap.parse_args(argv)
    with open(args.page) as fh:
        page = fh.read()
    new = update(page, render(load(args.results)))
    if args.check:
        if new != page:
            print(f"{args.page} is stale: run python benchmarks/performance_tables.py", file=sys.stderr)
            return 1
        return 0
    if new != page:
        with open(args.page, "w") as fh:
            fh.write(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
