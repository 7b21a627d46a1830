"""One-off: builds benchmarks/results.csv from the per-run result files under benchmarks/results/ and a few
figures of the old docs/performance.md journal that no stored file holds. Run from the repository root at
the commit that still has benchmarks/results/ (this script leaves the tree with them)."""

import ast
import csv
import glob
import json
import math
import os
import re
import subprocess

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
RES = "benchmarks/results"
COLUMNS = ["date", "commit", "device", "case", "N", "replicas", "path", "precision", "metric", "value", "unit",
           "baseline", "baseline_value", "variant", "tables", "command", "source", "note"]


def git(*args):
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout


# the commit that stored each result file
ADDED = {}
cur = None
for line in git("log", "--diff-filter=A", "--name-only", "--format=@%h", "--", RES).splitlines():
    if line.startswith("@"):
        cur = line[1:]
    elif line.strip():
        ADDED.setdefault(line.strip(), cur)


BLOB = {}
for line in git("ls-tree", "-r", "HEAD", RES).splitlines():
    meta, path = line.split("\t", 1)
    BLOB[path] = meta.split()[2]


def src(rel):
    """A stored file as 'git cat-file -p BLOB' finds it, with its name inside its dated folder."""
    inner = rel[len(RES) + 1:].split("/", 1)
    return f"blob {BLOB[rel][:12]} ({inner[-1]})"


def cpu_name(date):
    return "CPU, 2-core Intel Xeon @ 2.00 GHz VM" if date <= "2026-12-16" else "CPU, 2-core AMD EPYC VM"


def gpu_name(name):
    return {"NVIDIA H100 80GB HBM3": "NVIDIA H100 80GB HBM3", "NVIDIA H200": "NVIDIA H200"}.get(name, name)


def dir_date(path):
    m = re.search(r"(2026-12-\d\d)", path)
    return m.group(1) if m else ""


def dir_device(path):
    if "h100" in path:
        return "NVIDIA H100 80GB HBM3"
    if "h200" in path:
        return "NVIDIA H200"
    return None


rows, seen = [], set()


def fin(x):
    return x is not None and not (isinstance(x, float) and math.isnan(x))


def add_engine_row(r, date, device, source, variant, command):
    case = r["case"]
    kind = "single" if case.startswith("single") else "ensemble"
    n = r["N"] // r["replicas"]
    path = r.get("step_path") or ("cpu" if device.startswith("CPU") else "graph")
    if device.startswith("CPU"):
        path = "cpu"
    key = (date, device, kind, n, r["replicas"], path, round(r["warplane_us"], 2), variant)
    if key in seen:
        return
    seen.add(key)
    shape = ""
    if r.get("block_dim"):
        shape = f"{r['block_dim']} threads x cluster {r.get('cluster')}"
    extra = [shape] if shape else []
    if r.get("sort_every"):
        extra.append(f"sort_every {r['sort_every']}")
    if r.get("shuffle"):
        extra.append("shuffled start")
    if r.get("smem") not in (None, "-"):
        extra.append(f"smem {r['smem']}")
    rows.append(dict(date=date, commit=ADDED.get(source, ""), device=device, case=kind, N=n, replicas=r["replicas"],
                     path=path, precision=r.get("precision", ""), metric="us_per_step", value=f"{r['warplane_us']:.4g}",
                     unit="us", baseline="naive Warp step, same run" if fin(r.get("naive_us")) else "",
                     baseline_value=f"{r['naive_us']:.4g}" if fin(r.get("naive_us")) else "",
                     variant=variant, tables="", command=command, source=src(source), note="; ".join(extra)))


BENCH_CMD = "python benchmarks/bench_engine.py --device {dev}"


def bench_command(device, r=None):
    cmd = BENCH_CMD.format(dev="cpu" if device.startswith("CPU") else "cuda:0")
    if r is not None:
        if r["case"].startswith("single"):
            cmd += f" --sizes {int(round(r['N'] ** 0.5))}"
        else:
            cmd += f" --sizes '' --ensembles {r['replicas']}"
        if r.get("step_path") in ("graph", "blocks") and not device.startswith("CPU"):
            cmd += f" --step-path {r['step_path']}"
    return cmd


# 1. bench_engine JSON files
for f in sorted(glob.glob(f"{RES}/**/*.json", recursive=True)):
    rel = os.path.relpath(f, ROOT)
    try:
        d = json.load(open(f))
    except Exception:
        continue
    if isinstance(d, dict) and "rows" in d and "name" in d and isinstance(d["rows"], list) and d["rows"] and "warplane_us" in d["rows"][0]:
        device = cpu_name(d["date"]) if d["device"] == "cpu" else gpu_name(d["name"])
        variant = os.path.splitext(os.path.basename(f))[0]
        variant = "" if variant.startswith(("2026", "bench_engine_cuda", "bench_engine_cpu")) else variant
        for r in d["rows"]:
            add_engine_row(r, d["date"], device, rel, variant, bench_command(device, r))

# 2. bench_engine printouts in logs ("device: ..." header, then one dict a row)
for f in sorted(glob.glob(f"{RES}/**/*.log", recursive=True)) + sorted(glob.glob(f"{RES}/**/*.txt", recursive=True)):
    rel = os.path.relpath(f, ROOT)
    text = open(f, errors="replace").read()
    if "{'case'" not in text:
        continue
    m = re.search(r"device: (\S+) \(([^)]*)\), warp [\d.]+, date (\S+),", text)
    if not m:
        continue
    dev, name, date = m.group(1), m.group(2), m.group(3).rstrip(",")
    device = cpu_name(date) if dev == "cpu" else gpu_name(name)
    variant = os.path.splitext(os.path.basename(f))[0]
    for line in text.splitlines():
        if line.startswith("{'case'"):
            r = ast.literal_eval(line.replace("nan", "None").replace("None", "float('nan')") if False else line.replace(": nan", ": None"))
            add_engine_row(r, date, device, rel, variant, bench_command(device, r))

# 3. the A/B scripts' tables: "LABEL  case  naive  warplane  steps/s  particle-steps/s  speed-up  path  block x cluster  smem"
TAB = re.compile(r"^(?P<label>.+?)\s+(?P<case>single N=\d+|ensemble \d+x\d+)\s+(?P<naive>nan|[\d.]+)\s+(?P<wl>[\d.]+)\s+\d+\s+[\d.e+]+\s+(?:nan|[\d.]+)\s+(?P<path>blocks|graph)\s+(?P<bd>\S+) x (?P<cl>\S+)")
for f in sorted(glob.glob(f"{RES}/**/table*.txt", recursive=True)) + sorted(glob.glob(f"{RES}/**/*vs*.txt", recursive=True)):
    rel = os.path.relpath(f, ROOT)
    date, device = dir_date(rel), dir_device(rel)
    if not device:
        continue
    for line in open(f):
        m = TAB.match(line.strip())
        if not m:
            continue
        case = m.group("case")
        if case.startswith("single"):
            n, R = int(case.split("=")[1]), 1
        else:
            R, n = map(int, case.split()[1].split("x"))
        r = dict(case=case, N=n * R, replicas=R, warplane_us=float(m.group("wl")),
                 naive_us=float(m.group("naive")) if m.group("naive") != "nan" else float("nan"),
                 step_path=m.group("path"), precision="float32",
                 block_dim=None if m.group("bd") == "None" else m.group("bd"),
                 cluster=None if m.group("cl") == "None" else m.group("cl"))
        add_engine_row(r, date, device, rel, m.group("label").strip(), bench_command(device, r))

# 4. cpu_vs_lammps JSON files: the per-round ratio, warplane's and LAMMPS's median step
for f in sorted(glob.glob(f"{RES}/**/*.json", recursive=True)):
    rel = os.path.relpath(f, ROOT)
    d = json.load(open(f)) if f.endswith(".json") else None
    if not (isinstance(d, dict) and "ratio_median" in d):
        continue
    wl = sorted(d["warplane_us"])[len(d["warplane_us"]) // 2]
    lm = sorted(d["lammps_us"])[len(d["lammps_us"]) // 2]
    device = cpu_name(d["date"])
    variant = os.path.relpath(f, os.path.join(ROOT, RES)).split(os.sep, 1)[-1].replace(".json", "")
    variant = "" if variant.startswith("2026") else variant
    cmd = f"python benchmarks/cpu_vs_lammps.py --rounds {d['rounds']}" + (" --precision float32" if d["precision"] == "float32" else "")
    note = f"rounds {d['rounds']} of {d['block']} steps, builder {d['builder']}, {d['lammps']}; ratio range {d['ratio_min']:.2f}-{d['ratio_max']:.2f}"
    base = dict(date=d["date"], commit=ADDED.get(rel, ""), device=device, case="cpu_vs_lammps", N=d["N"], replicas=1, path="cpu",
                precision=d["precision"], variant=variant, tables="", command=cmd, source=src(rel))
    rows.append(dict(base, metric="ratio_to_lammps", value=f"{d['ratio_median']:.3f}", unit="",
                     baseline="LAMMPS serial, interleaved rounds", baseline_value="", note="median over rounds of warplane/LAMMPS; " + note))
    rows.append(dict(base, metric="us_per_step", value=f"{wl:.4g}", unit="us",
                     baseline="LAMMPS serial, interleaved rounds", baseline_value=f"{lm:.4g}", note="medians over rounds; " + note))

# 5. Dask sweep overhead (bench_sweep_dask.py)
for f in sorted(glob.glob(f"{RES}/*bench_sweep_dask.json")):
    rel = os.path.relpath(f, ROOT)
    d = json.load(open(f))
    for cfg, med in d["medians"].items():
        wall = med["wall_s"] if isinstance(med, dict) else med
        rows.append(dict(date=d["date"], commit=ADDED.get(rel, ""), device=cpu_name(d["date"]), case="sweep_dask", N=6400,
                         replicas=d["points"], path="cpu", precision="float64", metric="wall_s", value=f"{wall:.4g}", unit="s",
                         baseline="in-process sweep, same run", baseline_value=f"{(d['medians']['in-process']['wall_s'] if isinstance(d['medians']['in-process'], dict) else d['medians']['in-process']):.4g}",
                         variant=cfg, tables="", command="python benchmarks/bench_sweep_dask.py", source=src(rel),
                         note=f"{d['points']} points of {d['steps']} steps, median of {d['rounds']} rounds"))

# 6. fast drives (bench_fast_drive.py)
for f in sorted(glob.glob(f"{RES}/**/fast_drive*.jsonl", recursive=True)):
    rel = os.path.relpath(f, ROOT)
    for line in open(f):
        d = json.loads(line)
        rows.append(dict(date=dir_date(rel), commit=ADDED.get(rel, ""), device="NVIDIA H100 80GB HBM3", case="fast_drive",
                         N=int(d["L"] ** 2), replicas=d["replicas"], path="graph", precision=d["precision"], metric="us_per_step",
                         value=f"{d['us_per_step']:.4g}", unit="us", baseline="", baseline_value="", variant=d["label"], tables="",
                         command="python benchmarks/bench_fast_drive.py", source=src(rel),
                         note=f"V0 = {d['V0']}, a_y/a_x = {d['friction_ratio']}; unsafe blocks {d['unsafe_blocks_timed']} of those timed"))

# 7. the t = 10^4 phase diagram (64 points, one batch of 64 replicas of N = 6400, 10^7 steps)
DIAG_CMD = "warplane sweep media/reproduction/sweeps/diagram_pp_t10000_seed3.toml --device cuda:0"
for f in sorted(glob.glob(f"{RES}/**/diagram_t10000/run.log", recursive=True)) + [f"{RES}/2026-12-24_h200_session20/3_diagram_blocks/diagram_blocks.log"]:
    rel = os.path.relpath(f, ROOT)
    m = re.search(r"wall (\d+) s", open(f).read())
    if not m:
        continue
    rows.append(dict(date=dir_date(rel), commit=ADDED.get(rel, ""), device=dir_device(rel), case="diagram_t10000", N=6400,
                     replicas=64, path="blocks", precision="float32", metric="wall_s", value=m.group(1), unit="s",
                     baseline="", baseline_value="", variant="", tables="", command=DIAG_CMD, source=src(rel),
                     note="the sweep command's wall time; 64 points equal the stored run's"))
f = f"{RES}/2026-12-25_h100_session25/diagram_t10000_walls.json"
for label, d in json.load(open(os.path.join(ROOT, f))).items():
    rows.append(dict(date="2026-12-25", commit=ADDED.get(f, ""), device=d["device_name"], case="diagram_t10000", N=6400,
                     replicas=64, path=d["step_path"], precision="float32", metric="wall_s", value=str(d["command_wall_seconds"]),
                     unit="s", baseline="", baseline_value="", variant=re.sub(r"^call\d+ ", "", label).strip("()"), tables="",
                     command=DIAG_CMD, source=src(f), note=f"the sweep command's wall time (the batch {d['batch_wall_seconds']:.1f} s); 64 points equal the stored run's"))

# 8. figures of the old journal that no stored file holds (docs/performance.md at the commit of `journal`)
journal = "docs/performance.md"
jtext = open(os.path.join(ROOT, journal)).read().splitlines()
jcommit = git("log", "-1", "--format=%h", "--", journal).strip()  # the journal as last written


def jline(snippet):
    if snippet.startswith("@"):
        return src(snippet[1:])
    for i, line in enumerate(jtext, 1):
        if snippet in line:
            return f"{journal}@{jcommit}:{i}"
    raise SystemExit(f"journal line not found: {snippet}")


J = []  # date, device, case, N, R, path, precision, metric, value, unit, baseline, baseline_value, variant, command, snippet, note
H100, H200, XEON, EPYC = "NVIDIA H100 80GB HBM3", "NVIDIA H200", cpu_name("2026-12-13"), cpu_name("2026-12-24")
J += [
    ("2026-12-24", H200, "diagram_t10000", 6400, 64, "graph", "float32", "wall_s", "405", "s", "", "", "graph path",
     "warplane sweep media/reproduction/sweeps/diagram_t10000.toml --device cuda:0", "| the sweep command's wall time (Python start",
     "the sweep command's wall time (batch 402.0 s)"),
    ("2026-12-13", H200, "diagram_t10000", 6400, 64, "graph", "float32", "wall_s", "431.8", "s", "", "", "",
     "warplane sweep media/reproduction/sweeps/diagram_t10000.toml", "| `warplane sweep media/reproduction/sweeps/diagram_t10000.toml` (thermo every 5000, C_yy every 20000 steps) | 64",
     "wall time of the production sweep"),
    ("2026-12-13", XEON, "sweep_workers", 6400, 1, "cpu", "float64", "wall_s", "7.3", "s", "1 worker, same run", "11.3", "2 workers",
     "python benchmarks/bench_sweep.py", "| `python benchmarks/bench_sweep.py` (20,000 steps a point)", "results identical"),
    ("2026-12-13", XEON, "sweep_workers", 6400, 1, "cpu", "float64", "wall_s", "20.2", "s", "1 worker, same run", "30.6", "2 workers",
     "python benchmarks/bench_sweep.py --steps 60000", "| `python benchmarks/bench_sweep.py --steps 60000`", "results identical"),
    ("2026-12-13", XEON, "single", 1600, 1, "cpu", "float64", "us_per_step", "232", "us", "naive Warp step, same run", "726", "",
     "python benchmarks/bench_engine.py --device cpu --sizes 40,80,160", "| single N = 1600 | 726 | 232 |", ""),
    ("2026-12-13", XEON, "single", 6400, 1, "cpu", "float64", "us_per_step", "574", "us", "naive Warp step, same run", "2737", "",
     "python benchmarks/bench_engine.py --device cpu --sizes 40,80,160", "| single N = 6400 | 2737 | **574** |", ""),
    ("2026-12-13", XEON, "single", 25600, 1, "cpu", "float64", "us_per_step", "2673", "us", "naive Warp step, same run", "8251", "",
     "python benchmarks/bench_engine.py --device cpu --sizes 40,80,160", "| single N = 25,600 | 8251 | 2673 |", ""),
    ("2026-12-13", H100, "graph_contents", 6400, 1, "graph", "float32", "us_per_step", "5.66", "us", "", "", "step kernels only, no rebuild test",
     "benchmarks/probe/step_breakdown.py (removed)", "| step kernels only (no rebuild test at all) | 5.66 |", ""),
    ("2026-12-13", H100, "graph_contents", 6400, 1, "graph", "float32", "us_per_step", "10.58", "us", "", "", "rebuild test every step",
     "benchmarks/probe/step_breakdown.py (removed)", "| an empty conditional node + the step kernel, every step | 10.58 |", ""),
]
for (date, device, case, n, R, path, prec, metric, value, unit, bl, blv, variant, cmd, snip, note) in J:
    rows.append(dict(date=date, commit=jcommit, device=device, case=case, N=n, replicas=R, path=path, precision=prec,
                     metric=metric, value=value, unit=unit, baseline=bl, baseline_value=blv, variant=variant, tables="",
                     command=cmd, source=jline(snip), note=note))

# 9. the levers: one row each, "after" in value and "before" in baseline_value, both from the same call
LEVERS = [
    # lever, kept?, why, device, date, N, R, path, metric, after, before, command, snippet
    ("replica blocks (one thread block or cluster a replica, no graph)", "kept", "one system 7.36 -> 3.96 us/step in the same call; the default CUDA path",
     H100, "2026-12-25", 6400, 1, "blocks", "us_per_step", "3.96", "7.36", "python benchmarks/bench_engine.py --device cuda:0 --sizes 80 [--step-path graph]", "@benchmarks/results/2026-12-25_h100_session25/launch_scan/table.txt"),
    ("clusters of 16 blocks up to 4 replicas (8 before)", "kept", "one system 4.31 -> 3.75 us/step; 8 replicas gain nothing, so they keep 8",
     H100, "2026-12-25", 6400, 1, "blocks", "us_per_step", "3.75", "4.31", "python benchmarks/bench_engine.py --device cuda:0 --sizes 80 --cluster 16|8", "One system on 16 blocks of 416 threads"),
    ("5000 steps a replica-block launch (against 1000)", "kept", "a launch costs ~180 us of host work: one system 3.96 (1000 steps a launch) -> 3.78 (5000); 200 -> 1000 gave 5.03 -> 4.32",
     H100, "2026-12-25", 6400, 1, "blocks", "us_per_step", "3.78", "3.96", "python benchmarks/bench_engine.py --device cuda:0 --graph-block 1000|5000", "2000 / 5000 steps a launch, 64 replicas"),
    ("rebuild flag through the cluster barrier", "kept on clusters", "an L2 round trip off every step's critical path; one block a replica keeps the global flag (__syncthreads_or there 68.2-68.8 against 64.7)",
     H100, "2026-12-25", 6400, 1, "blocks", "us_per_step", "3.52", "3.63", "python benchmarks/bench_engine.py --device cuda:0 --sizes 80", "| one system (16 × 416) | 3.63–3.65 µs/step | 3.52 µs/step |"),
    ("32-bit array offsets", "kept", "64 x 6400: 17.84 -> 15.55 us/step (fewer address instructions)",
     H200, "2026-12-24", 6400, 64, "blocks", "us_per_step", "15.55", "17.84", "python benchmarks/bench_engine.py --device cuda:0 --ensembles 64", "| 64 × 6400 (blocks × 2) | 17.84 / 17.69 |"),
    ("fast reciprocal for 1/r^2", "kept on the blocks only", "blocks 5.46 -> 5.16 us/step, but the graph path 7.30 -> 8.76, which keeps the division (same bits)",
     H100, "2026-12-25", 6400, 1, "blocks", "us_per_step", "5.16", "5.46", "python benchmarks/bench_engine.py --device cuda:0 --sizes 80", "system on the blocks 5.46–5.49 → 5.16–5.19"),
    ("neighbours gathered from a shared-memory copy of the replica", "dropped", "one system 7.00 -> 8.69 us/step (copy), 9.20 (push): the gathers were not the bottleneck",
     H100, "2026-12-24", 6400, 1, "blocks", "us_per_step", "8.69", "7.00", "python benchmarks/bench_engine.py --device cuda:0 (smem copy)", "| one system N = 6400 | 7.86 / 7.69 | **7.00 / 7.07** |"),
    ("the particle's own reads before the force loop", "dropped", "one system 3.52 -> 4.82 us/step: more registers live across the loop",
     H100, "2026-12-25", 6400, 1, "blocks", "us_per_step", "4.82", "3.52", "python benchmarks/bench_engine.py --device cuda:0 --sizes 80", "force loop, so that their latency would overlap the gathers — one system 4.82 µs/step"),
    ("a larger Verlet skin (0.6 for fast drives)", "dropped", "64 x 6400 at the bench state 25.27 -> 31.40 us/step on the GPU; no gain on the CPU either",
     H100, "2026-12-24", 6400, 64, "blocks", "us_per_step", "31.40", "25.27", "benchmarks/probe/drive_probe.py (removed)", "| bench | 25.27 | 31.40 | 46.38 |"),
    ("spatial sort along a Hilbert curve (sort_every 1000)", "kept, off by default", "restores a shuffled ensemble's speed (64 x 6400 9.37e9 -> 1.257e10 particle-steps/s); nothing to gain from the ordered start",
     H100, "2026-12-16", 6400, 64, "graph", "particle_steps_per_s", "1.257e10", "9.37e9", "python benchmarks/bench_engine.py --device cuda:0 --ensembles 64 --shuffle --sort-every 1000", "| new, shuffled order, `sort_every` 1000 |"),
    ("the list-test bound that grows with V0 (fast drives keep their graphs)", "kept", "8 x 6400 at V0 = 20: 83.91 -> 14.24 us/step, no block redone step by step",
     H100, "2026-12-17", 6400, 8, "graph", "us_per_step", "14.24", "83.91", "python benchmarks/bench_fast_drive.py", "| old (f4f4af2) | 83.91 / 84.85 |"),
    ("one Warp thread a CPU step (serial pair loop)", "kept", "warplane/LAMMPS 0.69 -> 0.50 (medians of three runs' first)",
     XEON, "2026-12-16", 6400, 1, "cpu", "ratio_to_lammps", "0.50", "0.69", "python benchmarks/cpu_vs_lammps.py", "| before (e5419f7) | 0.69 [0.47–0.74]"),
    ("CPU list build scanning each cell's tail", "kept", "one list build 1660 -> 1378 us (process CPU time)",
     EPYC, "2026-12-17", 6400, 1, "cpu", "us_per_build", "1378", "1660", "benchmarks/probe/build_probe.py (removed)", "| one list build, process CPU µs, median of 5 blocks"),
    ("CPU accessors without wp::index (32-bit offsets)", "kept", "warplane/LAMMPS 0.48 -> 0.41, alternated in one run",
     EPYC, "2026-12-24", 6400, 1, "cpu", "ratio_to_lammps", "0.41", "0.48", "python benchmarks/cpu_vs_lammps.py", "| warplane / LAMMPS, median per round, alternated (`cpu_offsets_ab/`) | 0.48, 0.48 |"),
    ("float32 on the CPU", "dropped", "warplane/LAMMPS 0.51 against 0.53 in float64: within the rounds' spread",
     EPYC, "2026-12-17", 6400, 1, "cpu", "ratio_to_lammps", "0.51", "0.53", "python benchmarks/cpu_vs_lammps.py --precision float32", "| float32, core 1 | 0.51 [0.41–0.66]"),
    ("neighbour rows contiguous per particle on the CPU", "dropped", "542 against 492 us/step (rows by k kept)",
     EPYC, "2026-12-17", 6400, 1, "cpu", "us_per_step", "542", "492", "benchmarks/probe/pair_loop_probe.py (removed)", "| 6 × 500 | 542 | 492 |"),
]
for (lever, verdict, why, device, date, n, R, path, metric, after, before, cmd, snip) in LEVERS:
    source = jline(snip)
    rows.append(dict(date=date, commit=ADDED.get(snip[1:], jcommit) if snip.startswith('@') else jcommit, device=device, case="lever", N=n, replicas=R, path=path,
                     precision="float64" if device.startswith("CPU") else "float32", metric=metric, value=after,
                     unit={"us_per_step": "us", "us_per_build": "us"}.get(metric, ""), baseline="the same call without the lever",
                     baseline_value=before, variant=lever, tables="levers", command=cmd, source=source, note=f"{verdict}: {why}"))

# 10. what the block kernel's time is bound by: Nsight Compute on one 200-step launch of 64 x 6400 (H100)
PROFILE_CMD = "ncu --section SpeedOfLight on one replica-block launch of 64 x 6400 (bench_engine.py's state)"
for metric, value, unit, snip in [
        ("us_per_step_under_profiler", "23.8", "us", "23.8 µs/step under the profiler"),
        ("issue_slots_busy", "55.8", "%", "23.8 µs/step under the profiler, issue"),
        ("l1_hit_rate", "77", "%", "slots busy 55.8 % (IPC 2.38 of 4), L1 hit rate 77 %"),
        ("l2_hit_rate", "89", "%", "slots busy 55.8 % (IPC 2.38 of 4), L1 hit rate 77 %, L2 89 %"),
        ("dram_throughput", "11.7", "% of peak", "DRAM throughput 11.7 % — neither"),
        ("instructions_per_particle_step", "870", "", "**~870 instructions a particle a step**")]:
    line = jline(snip)
    rows.append(dict(date="2026-12-24", commit=jcommit, device=H100, case="profile", N=6400, replicas=64, path="blocks",
                     precision="float32", metric=metric, value=value, unit=unit, baseline="", baseline_value="",
                     variant="", tables="", command=PROFILE_CMD, source=line,
                     note="the block kernel of 2026-12-24 (32 registers, 1024 threads a block, global gathers)"))

# 11. which rows the page's tables draw (the tables column)
def tag(r, t):
    r["tables"] = " ".join(sorted(set(r["tables"].split()) | {t}))


for r in rows:
    s, v = r["source"], r["variant"]
    cur = False
    if r["date"] == "2026-12-25" and r["device"].startswith("NVIDIA H100"):
        cur = ("(flag_ab/single_flag.log)" in s or ("(flag_ab/bench_flag.log)" in s and r["replicas"] == 8)
               or ("(flag_ab/flag1_vs_flagall.txt)" in s and v == "new") or ("(launch_scan/table.txt)" in s and v == "graph")
               or (r["case"] == "diagram_t10000" and r["value"] == "176"))
    if r["date"] == "2026-12-24" and r["device"] == "NVIDIA H200":
        cur = "bench_ab/bench_new." in s or (r["case"] == "diagram_t10000" and r["value"] == "208")
    if r["device"].startswith("CPU, 2-core AMD"):
        cur = ("bench_cpu_after_" in s and r["case"] == "single") or (r["date"] == "2026-12-25" and r["case"] == "cpu_vs_lammps")
    if cur:
        tag(r, "current")
    if r["date"] == "2026-12-13" and r["case"] == "single" and (r["device"].startswith("NVIDIA H100") or r["device"].startswith("CPU")):
        tag(r, "scaling")

rows.sort(key=lambda r: (r["date"], r["device"], r["case"], int(r["replicas"]), r["source"], r["variant"]))
with open(os.path.join(ROOT, "benchmarks", "results.csv"), "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
print(len(rows), "rows")
