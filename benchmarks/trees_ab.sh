#!/usr/bin/env bash
# GPU A/B of this tree against older ones, on one warm machine (Warp under /tmp/site):
#   export PYTHONPATH=/tmp/site:$PWD
#   TREES="base=.device/base_warplane.tgz" bash benchmarks/trees_ab.sh        # $OUT/trees_ab, a table last
# TREES: name=tarball pairs, each `git archive COMMIT warplane | gzip`; this tree is "new".  Parts (PARTS,
# default "test bits drive bench single diagram"):
#   test     tests/test_cuda.py on this tree
#   blocks   tests/test_cuda.py on this tree with WARPLANE_MIN_REPLICAS=1 ("auto" takes the blocks from
#            one replica on: the check before blocks.MIN_REPLICAS may become 1)
#   bits     benchmarks/probe/bits_ab.py: every tree against the first of TREES (the same bits, or not)
#   drive    benchmarks/probe/drive_probe.py --cases $AB_CASES --skins 0.4, the trees alternated $ROUNDS times
#   bench    benchmarks/bench_engine.py (one system, 8, 64, 256 replicas), alternated likewise
#   single   benchmarks/bench_engine.py --step-path blocks (one system and 2 replicas on the blocks), likewise
#   diagram  benchmarks/diagram_gap.py --t-end $T_END on this tree
# The scripts import the tree that PYTHONPATH names (bench_engine.py and diagram_gap.py check for it).
# `test` and `diagram` need gsd on the machine: carry .device/w2 (its wheel) in the `finish` call and
# install it as in performance.md (session 23's first run of this script lacked it: one test and the
# diagram part failed on the import).
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/trees_ab_out}; R=$OUT/trees_ab; mkdir -p $R
PARTS=${PARTS:-test bits drive bench single diagram}
ROUNDS=${ROUNDS:-2}
AB_CASES=${AB_CASES:-bench,v2,v10,diagram}
has() { case " $PARTS " in *" $1 "*) return 0;; esac; return 1; }
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $R/table.txt
names=""
for pair in ${TREES:-}; do
  name=${pair%%=*}; tgz=${pair#*=}
  rm -rf /tmp/tree_$name && mkdir -p /tmp/tree_$name && tar xzf "$tgz" -C /tmp/tree_$name || { echo "tree $name: no $tgz" >> $R/table.txt; continue; }
  names="$names $name"
done
names="$names new"
dir() { [ "$1" = new ] && echo "$PWD" || echo "/tmp/tree_$1"; }
if has test; then
  timeout 240 python3 -m pytest -q -x tests/test_cuda.py > $R/test_cuda.log 2>&1
  echo "test_cuda.py (this tree): rc $? $(tail -1 $R/test_cuda.log)" >> $R/table.txt
fi
if has blocks; then
  WARPLANE_MIN_REPLICAS=1 timeout 300 python3 -m pytest -q tests/test_cuda.py > $R/test_cuda_blocks.log 2>&1
  echo "test_cuda.py, WARPLANE_MIN_REPLICAS=1: rc $? $(tail -1 $R/test_cuda_blocks.log)" >> $R/table.txt
fi
if has bits; then
  first=$(echo $names | cut -d' ' -f1)
  for t in $names; do
    cmp=""; [ $t != $first ] && cmp="--compare /tmp/bits_$first.npz"
    PYTHONPATH=/tmp/site:$(dir $t) timeout 150 python3 benchmarks/probe/bits_ab.py --save /tmp/bits_$t.npz $cmp \
      > $R/bits_$t.log 2>&1
    rc=$?
    [ $t != $first ] && echo "bits_ab $t vs $first: rc $rc $(tail -1 $R/bits_$t.log)" >> $R/table.txt
  done
fi
for k in $(seq $ROUNDS); do
  for t in $names; do
    if has drive; then
      PYTHONPATH=/tmp/site:$(dir $t) timeout 150 python3 benchmarks/probe/drive_probe.py --cases $AB_CASES --skins 0.4 \
        >> $R/drive_$t.log 2>&1 || echo "drive $t: rc $?" >> $R/table.txt
    fi
    if has bench; then
      PYTHONPATH=/tmp/site:$(dir $t) timeout 120 python3 benchmarks/bench_engine.py --device cuda:0 --sizes 80 \
        --ensembles 8,64,256 --steps 20000 --repeats 3 >> $R/bench_$t.log 2>&1 || echo "bench $t: rc $?" >> $R/table.txt
    fi
    if has single; then
      PYTHONPATH=/tmp/site:$(dir $t) timeout 120 python3 benchmarks/bench_engine.py --device cuda:0 --sizes 80 \
        --ensembles 2 --steps 20000 --repeats 3 --step-path blocks >> $R/single_$t.log 2>&1 || echo "single $t: rc $?" >> $R/table.txt
    fi
  done
done
for t in $names; do
  [ -f $R/drive_$t.log ] && grep -h "us/step" $R/drive_$t.log | sed "s/^/drive_$t  /" >> $R/table.txt
  [ -f $R/bench_$t.log ] && grep -hE "^(single|ensemble)" $R/bench_$t.log | sed "s/^/bench_$t  /" >> $R/table.txt
  [ -f $R/single_$t.log ] && grep -hE "^(single|ensemble)" $R/single_$t.log | sed "s/^/blocks_$t  /" >> $R/table.txt
done
if has diagram; then
  timeout 200 python3 benchmarks/diagram_gap.py --t-end ${T_END:-1000} --out /tmp/dg_new > $R/diagram_gap.log 2>&1 \
    || echo "diagram_gap: rc $?" >> $R/table.txt
  tail -4 $R/diagram_gap.log | sed "s/^/diagram  /" >> $R/table.txt
fi
(cd $OUT && tar czf trees_ab.tgz trees_ab)
cat $R/table.txt
