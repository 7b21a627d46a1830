#!/usr/bin/env bash
# The replica-block kernel's register budget on a GPU, one call: bench_engine.py on the block path with
# WARPLANE_BLOCK_REGS in ${REGS_LIST:-0 64} (0: __launch_bounds__(1024), the compiler's choice; N:
# __maxnreg__(N)) alternated twice, 8, 64 and 256 replicas of N = 6400 and one system, the graph path
# before and after; then Nsight Compute (if installed) on one 200-step launch of 64 replicas for each
# budget of ${NCU_REGS:-0 64}: registers, local-memory (spill) requests, issue slots.  Rows are named
# r<REGS>_<round>.  (Session 22 timed a force-loop unroll of 8 here too: no gain, since removed.)  Usage (Warp under /tmp/site):
#   export PYTHONPATH=/tmp/site:$PWD; bash benchmarks/regs_check.sh        # results under $OUT/regs, a table last
# LEAN=1: 64 replicas and one system only, one round.  EXTRAS=1: also 800 threads x 2 blocks a replica
# and float64 at 1024 and 512 threads a block.  The table is kept in /tmp/regs_check_table.txt for
# regs_followup.sh on the same machine.
set -uo pipefail
export PYTHONUNBUFFERED=1 WARPLANE_BLOCK_SMEM=0
OUT=${OUT:-/tmp/regs_check_out}; R=$OUT/regs; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $R/card.txt
S="--device cuda:0 --steps ${STEPS:-20000} --repeats 3"
. benchmarks/bench_run.sh
run() { local name=$1 regs=$2; shift 2; WARPLANE_BLOCK_REGS=$regs bench_run $name "$@"; }
if [ "${LEAN:-0}" = 1 ]; then ROUNDS=a; ENS=64; else ROUNDS="a b"; ENS=8,64,256; fi
run graph_a 0 --sizes 80 --ensembles 64 --step-path graph
for rep in $ROUNDS; do
  for regs in ${REGS_LIST:-0 64}; do run "r${regs}_$rep" $regs --sizes 80 --ensembles $ENS --step-path blocks; done
done
[ "${LEAN:-0}" = 1 ] || run graph_b 0 --sizes 80 --ensembles 64 --step-path graph
if [ "${EXTRAS:-0}" = 1 ]; then
  # 800 threads x 2 blocks = 1600 a replica: 4 full rounds of the particle loop at N = 6400, where 2048
  # threads run 3 and a fourth for 1 thread in 8 (27 of 32 lanes active in the profile)
  run bd800_r64 64 --sizes '' --ensembles 64 --step-path blocks --block-dim 800 --cluster 2
  # float64 (cubin_regs.py): 1024 threads, 64 registers and a 112-byte frame either way; 512 threads under
  # launch bounds 64 and a 160-byte frame, at __maxnreg__(128) 120 and none
  run f64_bd1024 0 --sizes 80 --ensembles 64 --step-path blocks --precision float64 --block-dim 1024
  run f64_bd512 0 --sizes 80 --ensembles 64 --step-path blocks --precision float64 --block-dim 512
  run f64_bd512_r128 128 --sizes 80 --ensembles 64 --step-path blocks --precision float64 --block-dim 512
fi
if command -v ncu > /dev/null; then
  cat > $R/p.py <<'PY'
import warplane as wl
p = wl.Params(L=80.0, V0=10.0, init_steps=0)
e = wl.Ensemble([p] * 64, seeds=list(range(64)), device="cuda:0", precision="float32", step_path="blocks")
e.run(2200)
PY
  for regs in ${NCU_REGS:-0 64}; do
    WARPLANE_BLOCK_REGS=$regs timeout 120 ncu --kernel-name regex:run_blocks \
      --launch-skip 10 --launch-count 1 \
      --section SpeedOfLight --section LaunchStats --section MemoryWorkloadAnalysis --section ComputeWorkloadAnalysis \
      --section WarpStateStats --section SourceCounters --section InstructionStats \
      python3 $R/p.py > $R/ncu_r$regs.txt 2>&1
    echo "ncu r$regs: $(grep -hE 'Registers Per Thread|Local Memory Spilling Requests  |Duration|Issue Slots Busy|^ +Executed Instructions ' \
      $R/ncu_r$regs.txt | awk '{print $(NF)}' | tr '\n' ' ')(ms, issue %, spill requests, instructions, registers: in the report's order)" >> $R/table.txt
  done
fi
(cd $OUT && tar czf regs_check.tgz regs)
cp $R/table.txt /tmp/regs_check_table.txt 2>/dev/null   # for regs_followup.sh on the same machine
cat $R/failed.txt 2>/dev/null
cat $R/table.txt
