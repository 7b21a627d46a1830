#!/usr/bin/env bash
# GPU probe (one warm machine, Warp under /tmp/site): the replica blocks on a non-portable cluster of 16
# blocks against 8, longer replica-block launches (graph_block 1000 against 200), and the graph path of
# this tree against variants of it (TREES as in trees_ab.sh: name=tarball of a warplane/ folder).
#   export PYTHONPATH=/tmp/site:$PWD
#   TREES="div=.device/tree_div.tgz mi=.device/tree_mi.tgz" bash benchmarks/probe/cluster_chunk_ab.sh
# Writes $OUT/cluster_chunk/ (logs, table.txt) and prints the table last.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/cluster_chunk_out}; R=$OUT/cluster_chunk; mkdir -p $R
ROUNDS=${ROUNDS:-2}
B="python3 benchmarks/bench_engine.py --device cuda:0 --sizes 80 --steps 20000 --repeats 3"
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $R/table.txt
WARPLANE_MIN_REPLICAS=1 WARPLANE_BLOCK_CLUSTER=16 timeout 240 python3 -m pytest -q -x tests/test_cuda.py \
  > $R/test_c16.log 2>&1
echo "test_cuda.py, WARPLANE_MIN_REPLICAS=1 WARPLANE_BLOCK_CLUSTER=16: rc $? $(tail -1 $R/test_c16.log)" >> $R/table.txt
names=""
for pair in ${TREES:-}; do
  name=${pair%%=*}; tgz=${pair#*=}
  rm -rf /tmp/tree_$name && mkdir -p /tmp/tree_$name && tar xzf "$tgz" -C /tmp/tree_$name && names="$names $name"
done
for k in $(seq $ROUNDS); do
  for c in 8 16; do
    for gb in 200 1000; do
      timeout 150 $B --ensembles 2,8 --step-path blocks --cluster $c --graph-block $gb 2>&1 \
        | grep -E "^(single|ensemble)" | sed "s/^/c$c gb$gb  /" >> $R/blocks.log
    done
  done
  for gb in 200 1000; do
    timeout 150 $B --sizes "" --ensembles 64 --graph-block $gb 2>&1 | grep -E "^(single|ensemble)" \
      | sed "s/^/auto gb$gb  /" >> $R/blocks.log
  done
  for t in new $names; do
    d=$PWD; [ $t != new ] && d=/tmp/tree_$t
    PYTHONPATH=/tmp/site:$d timeout 150 $B --step-path graph 2>&1 | grep -E "^single" | sed "s/^/graph_$t  /" \
      >> $R/graph.log
  done
done
sort -s -k1,2 $R/blocks.log >> $R/table.txt
sort -s -k1,1 $R/graph.log >> $R/table.txt
(cd $OUT && tar czf cluster_chunk.tgz cluster_chunk)
cat $R/table.txt
