"""CPU sweep throughput: the same 8 state points one by one (the baseline) and in worker processes.

    python benchmarks/bench_sweep.py [--workers 2] [--steps 20000]

Points: L = 20 (N = 400), V0 in {2, 4}, a_y/a_x in {0.2, 1}, seeds {0, 1}; wall time includes
starting the workers.  Prints a table last.
"""

import argparse
import datetime
import os
import platform
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from warplane.sweep import SweepConfig, load_results, run_sweep  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--steps", type=int, default=20000)
    a = ap.parse_args(argv)
    rows, results = [], {}
    for workers in (1, a.workers):
        cfg = SweepConfig.from_dict({"params": {"L": 20.0, "init_steps": 200},
                                     "sweep": {"V0": [2.0, 4.0], "friction_ratio": [0.2, 1.0], "seeds": [0, 1]},
                                     "run": {"steps": a.steps, "thermo_every": 1000, "workers": workers}},
                                    name="bench")
        with tempfile.TemporaryDirectory() as out:
            t = time.perf_counter()
            run_sweep(cfg, out, progress=False)
            rows.append((workers, time.perf_counter() - t))
            results[workers] = {r["key"]: r["order_parameter"] for r in load_results(out)}
    same = results[1] == results[a.workers]
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical cores, "
          f"{datetime.date.today()}, 8 points x {a.steps} steps, results identical: {same}")
    print(f"{'workers':>8} {'wall s':>8} {'speed-up':>9}")
    for w, t in rows:
        print(f"{w:>8} {t:>8.1f} {rows[0][1] / t:>9.2f}")


if __name__ == "__main__":
    main()
