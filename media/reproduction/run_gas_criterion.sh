#!/bin/bash
# The gas-criterion runs of docs/reproduction.md ("The gas-like phase"), exactly as run (2026-12-16,
# 2-core CPU shared with other jobs, float64, one core a run; 25-31 min wall a run at L = 40 under that
# load, ~7 CPU-minutes), then the stored table.  SCRATCH holds the frames (~3 MB a run, not stored).
set -e
S=${1:-/tmp/gas4}
R=media/reproduction/run_gas_criterion.py
python $R --out $S --points 20,1 4,0                       # L = 40, t = 800, frames every 4 from t = 400
python $R --out $S --points 15,1                           # (run in parallel with the line above)
python $R --out $S --points 10,1
python $R --out ${S}_L20 --L 20 --points 20,1 4,0 --t-end 600 --average-from 300 --frame-every 3
python $R --out ${S}_b --points 5,0.2 --t-end 600 --average-from 300
# L = 80 (2026-12-16, session 5; one core a run, 2 runs at a time, niced, 18-23 min each at t = 800):
python $R --out ${S}_L80 --L 80 --points 20,1                # and, in parallel, 15,1; then 4,0 and 5,0.2
python $R --out ${S}_L80 --L 80 --points 15,1
python $R --out ${S}_L80 --L 80 --points 4,0
python $R --out ${S}_L80 --L 80 --points 5,0.2
python $R --out ${S}_L80_t2000 --L 80 --points 20,1 --t-end 2000 --average-from 1200 --frame-every 8   # || 15,1
python $R --out ${S}_L80_t2000 --L 80 --points 15,1 --t-end 2000 --average-from 1200 --frame-every 8
# L = 80 hot states to t = 3200 (2026-12-16, session 6; niced, one core a run, ~23 time units a minute beside other work;
# checkpointed every 100: the same command again continues an interrupted run bit for bit; the
# runs were started with --t-end 5000, then 4000, and continued from their checkpoints as they stand here):
python $R --out ${S}_L80_t3200 --L 80 --points 15,1 --t-end 3200 --average-from 2400 --frame-every 8 --checkpoint-every 100  # || 20,1
python $R --out ${S}_L80_t3200 --L 80 --points 20,1 --t-end 3200 --average-from 2400 --frame-every 8 --checkpoint-every 100
python media/reproduction/gas_criterion.py $S ${S}_L20 ${S}_b ${S}_L80 ${S}_L80_t2000 ${S}_L80_t3200   # -> results/gas_criterion/gas_criterion.json
# (20, 1) at L = 80 continued from its t = 3200 checkpoint (2026-12-17, session 8; a copy of the t = 3200
# checkpoint in ${S}_L80_t10000, one core, niced; started with --average-from 5000, restarted at t = 3700
# with 4000 so that frames start at t = 4000; stopped when the session's time ran out, then written out
# from its last checkpoint by the same command with --t-end 1, and analysed on its own):
python $R --out ${S}_L80_t10000 --L 80 --points 20,1 --t-end 10000 --average-from 4000 --frame-every 10 --checkpoint-every 100
python $R --out ${S}_L80_t10000 --L 80 --points 20,1 --t-end 1 --average-from 4000 --frame-every 10 --checkpoint-every 100
# continued again (2026-12-17, session 9): the written-out V0=20 npz deleted, the first command above
# resumed (20, 1) from t = 5800 to 9400, and the same with --points 15,1 resumed (15, 1) from its t = 3200
# checkpoint (a copy of the one in ${S}_L80_t3200) to 6900 (one core each, niced); both stopped when the session's time ran out and written
# out from their last checkpoints with --t-end 1 (the second command, once per point), then analysed:
# continued to the end (2026-12-17, session 10): the two written-out npz deleted again, the first
# command above with --points 20,1 and with --points 15,1 (one core each, niced) resumed them from
# t = 9400 and 6900 and ran both to t = 10^4 (14 and 73 minutes); then analysed:
python media/reproduction/gas_criterion.py ${S}_L80_t10000 --long '' --out media/reproduction/results/gas_criterion/L80_hot_long --figure ''
python media/reproduction/gas_spectrum.py ${S}_L80_t10000 --out media/reproduction/results/gas_criterion/L80_hot_long --figure ''
# The psi criterion's runs (2026-12-17, session 11; one core each, niced, checkpointed every 100; frames
# every 10 from t = 1000, or from the t = 3900 resume for (20, 0.5), which was started with --average-from 4000):
python $R --out ${S}_V20 --L 80 --points 20,0.5 --t-end 10000 --average-from 1000 --frame-every 10 --checkpoint-every 100
python $R --out ${S}_V20 --L 80 --points 20,0 --t-end 10000 --average-from 1000 --frame-every 10 --checkpoint-every 100
python $R --out ${S}_V20_L40 --L 40 --points 20,0 20,0.5 --t-end 3000 --average-from 1000 --frame-every 10 --checkpoint-every 100
python $R --out ${S}_V20_L20 --L 20 --points 20,0 --t-end 3000 --average-from 1000 --frame-every 10 --checkpoint-every 100
# the L = 80 runs stopped when the session's time ran out, written out from their last checkpoints (the
# same two commands with --t-end 1), then analysed together:
python media/reproduction/gas_criterion.py ${S}_V20 ${S}_V20_L40 ${S}_V20_L20 --long '' --out media/reproduction/results/gas_criterion/V20_psi --figure ''
# psi of (20, 0) at L = 120 and 160 (2026-12-17, session 13; one core each, niced, checkpointed every 50; frames
# every 10 from t = 1000; L = 120 seed 0 took 3891 s to t = 2000, seed 1 (3435 s) followed on the freed core,
# L = 160 took 7858 s; scratch: ~21-38 MB a run, not stored):
python $R --out ${S}_V20_L120 --L 120 --points 20,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V20_L120 --L 120 --points 20,0 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V20_L160 --L 160 --points 20,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python media/reproduction/gas_criterion.py ${S}_V20_L120 ${S}_V20_L160 --long '' --out media/reproduction/results/gas_criterion/V20_psi_L120_160 --figure ''
# The V0 = 12.5 and 15 line of the L = 80 diagram at small a_y/a_x, and (20, 0.1) at L = 120 (2026-12-17,
# session 14; float64 CPU runs to t = 2000, frames every 10 from t = 1000, one core each, niced, checkpointed
# every 50; (15, 0) took 1456 s; no GPU machine could be had for the gas sweep's t = 10^4 rows):
python $R --out ${S}_V15_L80 --L 80 --points 15,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V15_L80 --L 80 --points 12.5,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V15_L80 --L 80 --points 15,0.1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V15_L80_s1 --L 80 --points 15,0 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V20_L120b --L 120 --points 20,0.1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V20_L80_s1 --L 80 --points 20,0.1 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V20_L80_s1 --L 80 --points 20,0 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V15_L80 --L 80 --points 17.5,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}_V20_L80_s2 --L 80 --points 20,0.1 --seed 2 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
# then analysed together (the 9 finished runs; checkpoints are skipped), and the figure from the stored results:
python media/reproduction/gas_criterion.py ${S}_V15_L80 ${S}_V15_L80_s1 ${S}_V20_L80_s1 ${S}_V20_L80_s2 ${S}_V20_L120b --long '' --out media/reproduction/results/gas_criterion/psi_edge --figure ''
python media/reproduction/gas_psi_line.py
# (20, 0.1) in larger boxes (2026-12-17, session 15; float64 CPU runs to t = 2000, frames every 10 from
# t = 1000, one core each, niced, checkpointed every 50; L = 120 seeds 1 and 2 one after the other on one
# core, L = 160 on the other):
python $R --out ${S}/V20_L120b_s1 --L 120 --points 20,0.1 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}/V20_L120b_s2 --L 120 --points 20,0.1 --seed 2 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out ${S}/V20_L160b --L 160 --points 20,0.1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python media/reproduction/gas_criterion.py ${S}/V20_L120b_s1 ${S}/V20_L120b_s2 ${S}/V20_L160b --long '' --out media/reproduction/results/gas_criterion/psi_box_V20_0.1 --figure ''
python media/reproduction/gas_psi_line.py
# (12.5, 0) and (15, 0) continued to t = 10^4 (2026-12-17, session 16; copies of their t = 2000 checkpoints
# from ${S}_V15_L80 in ${S}_V15_t10000, one core each, niced, frames every 10 from t = 5000; 4534 and 4598 s):
python $R --out ${S}_V15_t10000 --L 80 --points 15,0 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python $R --out ${S}_V15_t10000 --L 80 --points 12.5,0 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python media/reproduction/gas_criterion.py ${S}_V15_t10000 --long '' --out media/reproduction/results/gas_criterion/psi_edge_t10000 --figure ''
python media/reproduction/gas_psi_line.py
# then (15, 0.1) seed 0 and (15, 0) seed 1 the same way (copies of their t = 2000 checkpoints from ${S}_V15_L80
# and ${S}_V15_L80_s1 in ${S}_V15_t10000b; 4136 and 4141 s), analysed with the first two:
python $R --out ${S}_V15_t10000b --L 80 --points 15,0.1 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python $R --out ${S}_V15_t10000b --L 80 --points 15,0 --seed 1 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python media/reproduction/gas_criterion.py ${S}_V15_t10000 ${S}_V15_t10000b --long '' --out media/reproduction/results/gas_criterion/psi_edge_t10000 --figure ''
python media/reproduction/gas_psi_line.py
# The rows' points without a t = 10^4 run, from t = 0 (2026-12-18, session 17 on). One seed, i.e. one
# initial condition, per point, 10-22 in the order V0 = 12.5 at a_y/a_x = 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 1
# (10-16), V0 = 15 at 0.2, 0.3, 0.5, 0.7, 0.85, 1 (17-22); 23, 24 for V0 = 17.5 at 0, 0.1. Each set below:
# t10000_set DIR RESULTS POINT SEED [POINT SEED ...] runs its points (L = 80, t = 10^4, frames every 10 from
# t = 5000, checkpoints every 100: the same command resumes a run), then analyses DIR into
# results/gas_criterion/RESULTS and redraws gas_psi_line.png.
t10000_set() {
  local dir=$1 res=$2
  shift 2
  while [ $# -gt 0 ]; do
    python $R --out $dir --L 80 --points $1 --seed $2 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
    shift 2
  done
  python media/reproduction/gas_criterion.py $dir --long '' --out media/reproduction/results/gas_criterion/$res --figure ''
  python media/reproduction/gas_psi_line.py
}
# (15, 0.2) and (15, 1) took 5286 and 5601 s, one core each, niced; (15, 0.3) and (15, 0.5) (sessions 17-18)
# ~6300 and ~6400 s in two legs (the first cut by a session's end, the second resumed from the checkpoints
# at t = 5900 and 6400 by the same command):
t10000_set ${S}/rows_t10000 psi_rows_t10000 15,0.2 17 15,1.0 22 15,0.3 18 15,0.5 19
# (15, 0.7) and (15, 0.85) (session 19, 2026-12-24), one core each, niced, 4154 and 4130 s (a fast phase of the VM),
# analysed into a folder of their own (the earlier rows' run files are not kept):
t10000_set ${S}/rows_t10000b psi_rows_t10000b 15,0.7 20 15,0.85 21
# (12.5, 0.1) and (12.5, 1) (session 19), one core each, niced, 3196 and 3351 s:
t10000_set ${S}/rows_t10000c psi_rows_t10000c 12.5,0.1 10 12.5,1.0 16
# (12.5, 0.7) and (12.5, 0.85) (sessions 19 and 20, 2026-12-24), one core each, niced, in two legs: the
# same command resumed each from its checkpoint at t = 3100 and 3400 (second legs 2390 and 2279 s):
t10000_set ${S}/rows_t10000d psi_rows_t10000d 12.5,0.7 14 12.5,0.85 15
# (17.5, 0) and (17.5, 0.1) to t = 10^4 from t = 0 (session 20, 2026-12-24), one core each, niced, 3106 and 2908 s:
t10000_set ${S}/edge_t10000b psi_edge_t10000b 17.5,0.0 23 17.5,0.1 24
# (12.5, 0.2) and (12.5, 0.3) from t = 0 (session 20, 2026-12-24), one core each, niced, 3377 and 3410 s:
t10000_set ${S}/rows_t10000e psi_rows_t10000e 12.5,0.2 11 12.5,0.3 12
# (12.5, 0.5) from t = 0 (session 21, 2026-12-24), one core, niced, 3021 s:
t10000_set ${S}/rows_t10000f psi_rows_t10000f 12.5,0.5 13
