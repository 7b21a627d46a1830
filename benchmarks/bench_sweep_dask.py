"""CPU sweep on Dask: the same 16 state points in this process (the baseline), on ``--scheduler local:1``
and on ``local:2``, each configuration run ``--rounds`` times, alternately.

    python benchmarks/bench_sweep_dask.py [--rounds 2] [--steps 10000] [--out DIR]

Points: L = 20 (N = 400), V0 in {2, 4}, a_y/a_x in {0.2, 1}, seeds {0, 1, 2, 3}; on the CPU a point is
one Dask task.  "wall" is the whole sweep as the command line runs it, starting and stopping the local
cluster included; "sweep" leaves out the cluster's start and shutdown (the time of ``run_sweep``).
Overhead per task = (wall of local:1 - wall in-process) / 16, from the medians over rounds.  The load
average of the machine is recorded before each run (the machine may be shared: say so with the
figures).  Prints a table last and writes DIR/DATE_HHMM_cpu_bench_sweep_dask.json (the UTC start time;
DIR is the current directory by default); its figures go into benchmarks/results.csv (case sweep_dask).
"""

import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from warplane.sweep import SweepConfig, run_sweep  # noqa: E402

CONFIGS = ("in-process", "local:1", "local:2")


def point_files(out: Path) -> dict:
    """{file name: JSON minus the wall time, or {array name: bytes}} of a sweep directory."""
    files = {}
    for f in sorted((out / "points").glob("*")):
        if f.suffix == ".json":
            d = json.loads(f.read_text())
            d.pop("batch_wall_seconds", None)
            files[f.name] = d
        else:
            with np.load(f) as z:
                files[f.name] = {k: (z[k].dtype.str, z[k].tobytes()) for k in z.files}
    return files


def run_one(cfg: SweepConfig, how: str) -> dict:
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "sweep"
        t0 = time.perf_counter()
        if how == "in-process":
            t1 = t0
            summary = run_sweep(cfg, out, progress=False)
            t2 = time.perf_counter()
        else:
            from warplane.sweep.dask_runner import connect

            with connect(how) as client:
                t1 = time.perf_counter()
                summary = run_sweep(cfg, out, progress=False, client=client)
                t2 = time.perf_counter()
        wall = time.perf_counter() - t0
        assert len(summary["computed"]) == len(cfg.points()) and not summary["lost"], summary
        files = point_files(out)
    return {"config": how, "wall_s": wall, "sweep_s": t2 - t1, "cluster_start_s": t1 - t0,
            "cluster_stop_s": wall - (t2 - t0), "loadavg_before": load, "files": files}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--out", default=".")
    a = ap.parse_args(argv)
    cfg = SweepConfig.from_dict({"params": {"L": 20.0, "init_steps": 200},
                                 "sweep": {"V0": [2.0, 4.0], "friction_ratio": [0.2, 1.0], "seeds": [0, 1, 2, 3]},
                                 "run": {"steps": a.steps, "thermo_every": 1000}}, name="bench")
    n = len(cfg.points())
    started = datetime.datetime.now(datetime.timezone.utc)
    runs = []
    for r in range(a.rounds):
        for how in CONFIGS:
            run = run_one(cfg, how)
            run["round"] = r + 1
            runs.append(run)
            print(f"round {r + 1} {how:>10}: wall {run['wall_s']:6.1f} s, sweep {run['sweep_s']:6.1f} s "
                  f"(load average before {run['loadavg_before'][0]:.2f})", flush=True)
    reference = runs[0]["files"]
    identical = all(run["files"] == reference for run in runs)
    for run in runs:
        del run["files"]
    med = {how: {k: statistics.median(run[k] for run in runs if run["config"] == how)
                 for k in ("wall_s", "sweep_s", "cluster_start_s")} for how in CONFIGS}
    base = med["in-process"]["wall_s"]
    overhead = (med["local:1"]["wall_s"] - base) / n
    overhead_sweep = (med["local:1"]["sweep_s"] - med["in-process"]["sweep_s"]) / n
    today = started.date().isoformat()
    head = (f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, {today}, "
            f"started {started:%H:%M} UTC, {n} points (L = 20, N = 400) x {a.steps} steps, {a.rounds} rounds alternating, "
            f"point files identical across all runs: {identical}; load average now "
            f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    lines = [head, f"{'config':>10} {'wall s':>8} {'sweep s':>8} {'start s':>8} {'speed-up':>9}   (medians)"]
    for how in CONFIGS:
        m = med[how]
        lines.append(f"{how:>10} {m['wall_s']:>8.1f} {m['sweep_s']:>8.1f} {m['cluster_start_s']:>8.1f} "
                     f"{base / m['wall_s']:>9.2f}")
    lines.append(f"overhead per task (local:1 - in-process) / {n}: {overhead:.3f} s of wall, "
                 f"{overhead_sweep:.3f} s without the cluster's start and stop")
    print("\n".join(lines))
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, f"{started:%Y-%m-%d_%H%M}_cpu_bench_sweep_dask.json")
    with open(path, "w") as f:
        json.dump({"date": today, "started_utc": started.isoformat(timespec="seconds"), "machine": platform.platform(), "processor": platform.processor(),
                   "cpu_count": os.cpu_count(), "points": n, "steps": a.steps, "rounds": a.rounds,
                   "identical_point_files": identical, "runs": runs, "medians": med,
                   "overhead_per_task_s": overhead, "overhead_per_task_sweep_only_s": overhead_sweep,
                   "table": lines}, f, indent=1)
    print(f"wrote {path}")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
