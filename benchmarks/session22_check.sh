#!/usr/bin/env bash
# GPU checks of this tree against the carried older one (.device/base_warplane.tgz: `git archive COMMIT
# warplane | gzip`), Warp under /tmp/site; results in $OUT/s22_$PART, a table last.
#   PART=a: tests/test_cuda.py at this tree's defaults (automatic registers, blocks.REGS = None); the
#           same bits as the older tree (regs_followup.sh PARTS=bits: bits_ab.py, both at 64 registers); bench_engine.py at each tree's
#           defaults, one system and 8, 64, 256 replicas, the trees alternated twice.
#   PART=b: drive_probe.py and the graph path, the trees alternated at 64 registers (regs_followup.sh
#           PARTS=ab), then diagram_gap.py --t-end 1000 at the defaults.
#   export PYTHONPATH=/tmp/site:$PWD; PART=a bash benchmarks/session22_check.sh
set -uo pipefail
export PYTHONUNBUFFERED=1
PART=${PART:-a}
OUT=${OUT:-/tmp/s22_out}; R=$OUT/s22_$PART; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $R/card.txt
if [ $PART = a ]; then
  timeout 200 python3 -m pytest -q -x tests/test_cuda.py > $R/test_cuda.log 2>&1
  echo "test_cuda.py (automatic registers): rc $? $(tail -1 $R/test_cuda.log)" >> $R/table.txt
  # the bits check (it also unpacks the older tree into /tmp/base for the timings below)
  OUT=$R REGS=64 PARTS=bits bash benchmarks/regs_followup.sh > $R/bits.log 2>&1
  grep "^bits_ab" $R/regs_followup/table.txt >> $R/table.txt
  for tree in /tmp/base $PWD /tmp/base $PWD; do
    tag=$([ $tree = /tmp/base ] && echo base || echo new)
    PYTHONPATH=/tmp/site:$tree timeout 100 python3 benchmarks/bench_engine.py --device cuda:0 --sizes 80 \
      --ensembles 8,64,256 --steps 20000 --repeats 3 >> $R/bench_$tag.log 2>&1 || echo "bench $tag: rc $?" >> $R/table.txt
  done
  for tag in base new; do grep -hE "^(single|ensemble)" $R/bench_$tag.log | sed "s/^/defaults_$tag  /" >> $R/table.txt; done
else
  OUT=$R REGS=64 PARTS=ab AB_CASES=${AB_CASES:-bench,v2,v10,diagram} bash benchmarks/regs_followup.sh > $R/ab.log 2>&1
  cat $R/regs_followup/table.txt >> $R/table.txt
  timeout 150 python3 benchmarks/diagram_gap.py --t-end ${T_END:-1000} --out /tmp/dg_auto > $R/diagram_gap.log 2>&1 \
    || echo "diagram_gap: rc $?" >> $R/table.txt
  tail -4 $R/diagram_gap.log | sed "s/^/auto  /" >> $R/table.txt
fi
rm -f $R/*.tgz
(cd $OUT && tar czf s22_$PART.tgz s22_$PART)
cat $R/table.txt
