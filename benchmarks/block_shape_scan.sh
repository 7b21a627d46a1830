#!/usr/bin/env bash
# The replica-block path's shape on one GPU: threads a block (512, 1024) x blocks a replica (1, 2, 4;
# 8 for one system), at 64 and 256 replicas of N = 6400 and for one system, with the graph path as
# the baseline at the start and the end of the same call (bench_engine.py, best of 3 x 20,000 steps).
# Usage (Warp under /tmp/site):  export PYTHONPATH=/tmp/site:$PWD; bash benchmarks/block_shape_scan.sh
# Results in $OUT/block_shape_scan.tgz, a table last.  About 2 minutes on an H200.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/block_shape_scan_out}
R=$OUT/r; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $R/card.txt
date -u +%FT%TZ >> $R/card.txt
S="--device cuda:0 --steps 20000 --repeats 3"
run() {
  local name=$1; shift
  timeout 90 python3 benchmarks/bench_engine.py $S "$@" --out $R/$name > $R/$name.log 2>&1 || echo "$name: rc $?" >> $R/failed.txt
  grep -hE "^(single|ensemble)" $R/$name.log | sed "s/^/$name  /" >> $R/table.txt
}
run graph_a --sizes 80 --ensembles 64,256 --step-path graph
for bd in 512 1024; do
  for c in 1 2 4; do run "e64_bd${bd}_c$c" --sizes '' --ensembles 64 --step-path blocks --block-dim $bd --cluster $c; done
done
run e256_bd512_c1 --sizes '' --ensembles 256 --step-path blocks --block-dim 512 --cluster 1
run e256_bd1024_c1 --sizes '' --ensembles 256 --step-path blocks --block-dim 1024 --cluster 1
run single_bd512_c8 --sizes 80 --ensembles '' --step-path blocks --block-dim 512 --cluster 8
run single_bd1024_c8 --sizes 80 --ensembles '' --step-path blocks --block-dim 1024 --cluster 8
run graph_b --sizes 80 --ensembles 64,256 --step-path graph
(cd $OUT && tar czf block_shape_scan.tgz r)
cat $R/failed.txt 2>/dev/null
cat $R/table.txt
