#!/usr/bin/env bash
# The first GPU run of the replica-block path (warplane/blocks.py), one call on the GPU machine:
#   1. its CUDA tests (bitwise equality with the graph path, overflow redo, NaN report, path choice);
#   2. bench_engine.py on the graph path and on the block path, same call, same card;
#   3. $OUT/blocks_check.tgz and the tables last.
# Usage (Warp under /tmp/site):  export PYTHONPATH=/tmp/site:$PWD; bash benchmarks/blocks_check.sh
# Environment: SIZES (default 80), ENS (replica counts, default 16,64,256), C1=1 adds the block path with
# clusters off, BD=256 (or 512) adds another block size.  About 30 s on an H200.
# SCAN=1 instead: the block shape scan -- threads a block (512, 1024) x blocks a replica (1, 2, 4; 8 for
# one system) at 64 and 256 replicas of N = 6400 and for one system, best of 3 x 20,000 steps, the graph
# path before and after as the baseline, one table ($R/table.txt) last (about 90 s on an H200).
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/blocks_check_out}
R=$OUT/r; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $R/card.txt
date -u +%FT%TZ >> $R/card.txt
if [ "${SCAN:-0}" = 1 ]; then
  S="--device cuda:0 --steps 20000 --repeats 3"
  . benchmarks/bench_run.sh
  run() { bench_run "$@"; }
  run graph_a --sizes 80 --ensembles 64,256 --step-path graph
  for bd in 512 1024; do
    for c in 1 2 4; do run "e64_bd${bd}_c$c" --sizes '' --ensembles 64 --step-path blocks --block-dim $bd --cluster $c; done
  done
  for bd in 512 1024; do run "e256_bd${bd}_c1" --sizes '' --ensembles 256 --step-path blocks --block-dim $bd --cluster 1; done
  for bd in 512 1024; do run "single_bd${bd}_c8" --sizes 80 --ensembles '' --step-path blocks --block-dim $bd --cluster 8; done
  run graph_b --sizes 80 --ensembles 64,256 --step-path graph
  (cd $OUT && tar czf blocks_check.tgz r)
  cat $R/failed.txt 2>/dev/null
  cat $R/table.txt
  exit 0
fi
timeout 150 python3 -m pytest tests/test_cuda.py -q -rs -p no:cacheprovider -k "blocks or auto_path" > $R/test_blocks.log 2>&1
echo "tests: $(tail -n 1 $R/test_blocks.log)"
A="--device cuda:0 --sizes ${SIZES:-80} --ensembles ${ENS:-16,64,256} --steps 10000 --repeats 2"
runs="graph blocks"
timeout 110 python3 benchmarks/bench_engine.py $A --step-path graph --out $R/graph > $R/graph.log 2>&1
timeout 110 python3 benchmarks/bench_engine.py $A --step-path blocks --out $R/blocks > $R/blocks.log 2>&1
if [ "${C1:-0}" = 1 ]; then
  timeout 110 python3 benchmarks/bench_engine.py $A --step-path blocks --cluster 1 --out $R/blocks_c1 > $R/blocks_c1.log 2>&1
  runs="$runs blocks_c1"
fi
if [ -n "${BD:-}" ]; then
  timeout 110 python3 benchmarks/bench_engine.py $A --step-path blocks --block-dim $BD --out $R/blocks_bd$BD > $R/blocks_bd$BD.log 2>&1
  runs="$runs blocks_bd$BD"
fi
(cd $OUT && tar czf blocks_check.tgz r)
tail -n 3 $R/test_blocks.log
for t in $runs; do echo "== $t"; grep -E "^(case|single|ensemble)" $R/$t.log | tail -n 5; done
