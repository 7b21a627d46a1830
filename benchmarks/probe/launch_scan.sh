#!/usr/bin/env bash
# GPU probe (one warm machine, Warp under /tmp/site): steps a replica-block launch (WARPLANE_BLOCK_STEPS)
# and blocks a replica (WARPLANE_BLOCK_CLUSTER) for one system and small ensembles, the shipped defaults
# for 1-256 replicas, and the graph path's one system.
#   export PYTHONPATH=/tmp/site:$PWD && bash benchmarks/probe/launch_scan.sh    # $OUT/launch_scan, table last
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/launch_scan_out}; R=$OUT/launch_scan; mkdir -p $R
ROUNDS=${ROUNDS:-2}
# bench_engine.py times steps / repeats steps a run() call, and an ensemble of R replicas steps / (R / 4):
# enough that a run() holds several launches of up to 5000 steps (20,000 / 6,666 / 1,666 steps a call
# for one system / 64 / 256 replicas)
B="timeout 200 python3 benchmarks/bench_engine.py --device cuda:0 --repeats 3"
S="$B --sizes 80 --steps 60000"
row() { grep -E "^(single|ensemble)" | sed "s/^/$1  /"; }
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $R/table.txt
for k in $(seq $ROUNDS); do
  $S 2>&1 | row "defaults" >> $R/scan.log
  $B --sizes "" --steps 320000 --ensembles 2,8,64,256 2>&1 | row "defaults" >> $R/scan.log
  for st in 2000 5000; do
    WARPLANE_BLOCK_STEPS=$st $S 2>&1 | row "steps$st" >> $R/scan.log
    WARPLANE_BLOCK_STEPS=$st $B --sizes "" --steps 320000 --ensembles 64 2>&1 | row "steps$st" >> $R/scan.log
  done
  for c in 8 16; do
    WARPLANE_BLOCK_CLUSTER=$c $B --sizes "" --steps 320000 --ensembles 4 2>&1 | row "c$c" >> $R/scan.log
  done
  $B --sizes 80 --steps 20000 --step-path graph 2>&1 | row "graph" >> $R/scan.log
done
sort -s -k1,1 $R/scan.log >> $R/table.txt
(cd $OUT && tar czf launch_scan.tgz launch_scan)
cat $R/table.txt
