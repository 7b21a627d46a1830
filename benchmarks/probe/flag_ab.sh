#!/usr/bin/env bash
# GPU A/B (one warm machine, Warp under /tmp/site) of the replica blocks' rebuild flag: this tree against
# .device/tree_s25a.tgz (the flag read from global memory after every step's barrier) and
# .device/tree_flagall.tgz (the flag through the barrier for every shape: __syncthreads_or in one block),
# each `tar czf` of a warplane/ folder; tests/test_cuda.py on this tree first.  2026-12-25 (an H100):
# benchmarks/results/2026-12-25_h100_session25/flag_ab/flag1_vs_flagall.txt.
#   bash benchmarks/probe/flag_ab.sh
set -uo pipefail
export PYTHONPATH=/tmp/site:$PWD
for t in s25a flagall; do rm -rf /tmp/tree_$t; mkdir -p /tmp/tree_$t; tar xzf .device/tree_$t.tgz -C /tmp/tree_$t; done
timeout 120 python3 -m pytest -q tests/test_cuda.py 2>&1 | tail -2
for k in 1 2; do for t in s25a flagall new; do d=$PWD; [ $t != new ] && d=/tmp/tree_$t
  PYTHONPATH=/tmp/site:$d timeout 100 python3 benchmarks/bench_engine.py --device cuda:0 --sizes "" --steps 320000 \
    --ensembles 64,256 --repeats 3 2>&1 | grep -E "^ensemble" | sed "s/^/$t  /"
done; done
