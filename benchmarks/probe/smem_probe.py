"""The replica blocks' shared-memory modes, each in a process of its own (so that a fault in one does not
take the CUDA context of the others), all at once: 4 replicas of L = 20 (N = 400), 1001 steps on the block
path against the graph path, bit for bit (tests/test_cuda.py's test_blocks_equal_graph_bitwise).

    export PYTHONPATH=/tmp/site:$PWD; python3 benchmarks/probe/smem_probe.py [--precision float32]
"""
import argparse
import os
import subprocess
import sys

CHILD = r"""
import numpy as np, warplane as wl
base = wl.Params(L=20.0, V0=4.0, ax=5.0, init_steps=200)
params = [base.replace(V0=v, friction_ratio=fr) for v, fr in ((2.0, 1.0), (5.0, 0.2), (8.0, 0.5), (12.0, 1.0))]
g = wl.Ensemble(params, seeds=[0, 1, 2, 3], device="cuda:0", precision="{p}", step_path="graph")
b = wl.Ensemble(params, seeds=[0, 1, 2, 3], device="cuda:0", precision="{p}", step_path="blocks")
g.run(1001); b.run(1001)
same = all(np.array_equal(x.positions, y.positions) and np.array_equal(x.velocities, y.velocities)
           for x, y in zip(g.snapshots(), b.snapshots()))
print("RESULT", "same" if same else "DIFFERENT", b.engine._smem, b.engine._cluster)
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--precision", default="float64")
    ap.add_argument("--cases", default="0:8,copy:1,copy:8,push:1,push:2,push:8")
    a = ap.parse_args()
    procs = {}
    for case in a.cases.split(","):
        mode, c = case.split(":")
        env = dict(os.environ, WARPLANE_BLOCK_SMEM=mode, WARPLANE_BLOCK_CLUSTER=c)
        procs[case] = subprocess.Popen([sys.executable, "-c", CHILD.replace("{p}", a.precision)], env=env,
                                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for case, pr in procs.items():
        try:
            out, _ = pr.communicate(timeout=240)
        except subprocess.TimeoutExpired:
            pr.kill()
            out = "TIMEOUT"
        lines = [ln for ln in out.splitlines() if ln.startswith("RESULT")]
        errs = [ln for ln in out.splitlines() if "error" in ln.lower()][:2]
        print(f"{a.precision} {case:>8}: rc {pr.returncode} {lines[-1] if lines else ''} {' | '.join(errs)[:300]}")


if __name__ == "__main__":
    main()
