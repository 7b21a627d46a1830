#!/usr/bin/env bash
# The replica blocks' shared-memory gathers (warplane.blocks.SMEM) against their global-memory gathers
# (WARPLANE_BLOCK_SMEM=0 | copy | push) and the graph path, one call on the GPU machine:
#   PART=test   tests/test_cuda.py whole (bitwise equality of the block and graph paths, smem on);
#   PART=bench  bench_engine.py: graph, blocks with smem 0 / copy / push alternated twice, 8, 64 and 256
#               replicas of N = 6400 and one system, then 64 replicas in a shuffled order (--shuffle: what
#               a long run's mixing does to the particles' order in memory), one system in push mode on
#               clusters of 2 and 4 blocks (8 is the default), 2, 4, 8 replicas on both
#               paths (MIN_REPLICAS), the graph path again;
#   PART=diagram benchmarks/diagram_gap.py --t-end ${T_END:-1000} with smem ${MODES:-push 0}.
# Usage (Warp under /tmp/site):  export PYTHONPATH=/tmp/site:$PWD; PART=bench bash benchmarks/smem_check.sh
# Everything in $OUT/smem_check_$PART.tgz, a table last.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/smem_check_out}
PART=${PART:-bench}
R=$OUT/$PART; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $R/card.txt
date -u +%FT%TZ >> $R/card.txt
case $PART in
test)
  timeout ${TEST_LIMIT:-240} python3 -m pytest tests/test_cuda.py -q -rs -p no:cacheprovider ${TEST_K:+-k "$TEST_K"} \
    > $R/test_cuda.log 2>&1
  echo "rc $?" >> $R/test_cuda.log
  tail -n 15 $R/test_cuda.log > $R/table.txt ;;
bench)
  S="--device cuda:0 --steps ${STEPS:-20000} --repeats 3"
  . benchmarks/bench_run.sh
  run() {   # run NAME MODE ARGS...: MODE "" keeps the caller's WARPLANE_BLOCK_SMEM
    local name=$1 smem=$2; shift 2
    WARPLANE_BLOCK_SMEM=${smem:-${WARPLANE_BLOCK_SMEM:-}} bench_run $name "$@"
  }
  run graph_a "" --sizes 80 --ensembles 64,256 --step-path graph
  for rep in a b; do
    for smem in ${MODES:-0 copy push}; do
      run "blocks_${smem}_$rep" $smem --sizes 80 --ensembles 8,64,256 --step-path blocks
    done
  done
  for smem in ${MODES:-0 copy push}; do
    run "blocks_${smem}_shuf" $smem --sizes '' --ensembles 64 --step-path blocks --shuffle
  done
  case " ${MODES:-push} " in *" push "*) ;; *) C_SCAN="" ;; esac
  for c in ${C_SCAN-2 4}; do run "single_push_c$c" push --sizes 80 --ensembles '' --step-path blocks --cluster $c; done
  run graph_small "" --sizes '' --ensembles 2,4,8 --step-path graph          # MIN_REPLICAS: 2-8 replicas
  run blocks_small "" --sizes '' --ensembles 2,4,8 --step-path blocks
  run graph_b "" --sizes 80 --ensembles 64,256 --step-path graph ;;
diagram)
  for smem in ${MODES:-push 0}; do
    WARPLANE_BLOCK_SMEM=$smem timeout 280 python3 benchmarks/diagram_gap.py --t-end ${T_END:-1000} --out $R/smem$smem \
      > $R/diagram_smem$smem.log 2>&1 || echo "diagram smem$smem: rc $?" >> $R/failed.txt
    tail -n 6 $R/diagram_smem$smem.log | sed "s/^/smem$smem  /" >> $R/table.txt
  done
  rm -rf $R/smem*/*/checkpoints ;;
esac
(cd $OUT && tar czf smem_check_$PART.tgz $PART)
cat $R/failed.txt 2>/dev/null
cat $R/table.txt
