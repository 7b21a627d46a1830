#!/bin/bash
# The gas-criterion runs of docs/reproduction.md ("The gas-like phase"): float64 CPU runs of the
# paper's protocol, one core a run (the lines of a group are independent: run them side by side), each
# group followed by the analysis that wrote its stored results under
# media/reproduction/results/gas_criterion/.
#   bash media/reproduction/run_gas_criterion.sh SCRATCH
# SCRATCH holds the frames (3-40 MB a run; not stored).  Runs with --checkpoint-every resume from their
# checkpoint when the same command runs again (bit for bit), so a long run may be stopped and continued.
# Wall times: ~20 min a run at L = 40 and L = 80 to t = 800, 1-1.5 h at L = 80 to t = 2000 or 10^4 from a
# checkpoint at t = 2000, 1-2 h at L = 120-160 to t = 2000, on one core of a 2-core machine.
set -e
S=${1:?usage: run_gas_criterion.sh SCRATCH}
R=media/reproduction/run_gas_criterion.py
G=media/reproduction/results/gas_criterion

# kappa, psi, the spectrum and the energy balance at L = 20, 40 and 80 (results/gas_criterion/gas_criterion.json)
python $R --out $S/L40 --points 20,1 4,0                   # L = 40, t = 800, frames every 4 from t = 400
python $R --out $S/L40 --points 15,1
python $R --out $S/L40 --points 10,1
python $R --out $S/L20 --L 20 --points 20,1 4,0 --t-end 600 --average-from 300 --frame-every 3
python $R --out $S/L40b --points 5,0.2 --t-end 600 --average-from 300
python $R --out $S/L80 --L 80 --points 20,1
python $R --out $S/L80 --L 80 --points 15,1
python $R --out $S/L80 --L 80 --points 4,0
python $R --out $S/L80 --L 80 --points 5,0.2
python $R --out $S/L80_t2000 --L 80 --points 20,1 --t-end 2000 --average-from 1200 --frame-every 8
python $R --out $S/L80_t2000 --L 80 --points 15,1 --t-end 2000 --average-from 1200 --frame-every 8
python $R --out $S/L80_t3200 --L 80 --points 15,1 --t-end 3200 --average-from 2400 --frame-every 8 --checkpoint-every 100
python $R --out $S/L80_t3200 --L 80 --points 20,1 --t-end 3200 --average-from 2400 --frame-every 8 --checkpoint-every 100
python media/reproduction/gas_criterion.py $S/L40 $S/L20 $S/L40b $S/L80 $S/L80_t2000 $S/L80_t3200
python media/reproduction/gas_spectrum.py $S/L20 $S/L40 $S/L40b $S/L80 $S/L80_t2000 $S/L80_t3200 --stride 2

# (20, 1) and (15, 1) at L = 80 to t = 10^4, continued from copies of their t = 3200 checkpoints
# (results/gas_criterion/L80_hot_long/)
mkdir -p $S/L80_t10000 && cp $S/L80_t3200/*ckpt* $S/L80_t10000/ 2>/dev/null || true
python $R --out $S/L80_t10000 --L 80 --points 20,1 --t-end 10000 --average-from 4000 --frame-every 10 --checkpoint-every 100
python $R --out $S/L80_t10000 --L 80 --points 15,1 --t-end 10000 --average-from 4000 --frame-every 10 --checkpoint-every 100
python media/reproduction/gas_criterion.py $S/L80_t10000 --long '' --out $G/L80_hot_long --figure ''
python media/reproduction/gas_spectrum.py $S/L80_t10000 --stride 1 --out $G/L80_hot_long --figure ''

# psi at V0 = 20 against L (results/gas_criterion/V20_psi/)
python $R --out $S/V20 --L 80 --points 20,0.5 --t-end 10000 --average-from 1000 --frame-every 10 --checkpoint-every 100
python $R --out $S/V20 --L 80 --points 20,0 --t-end 10000 --average-from 1000 --frame-every 10 --checkpoint-every 100
python $R --out $S/V20_L40 --L 40 --points 20,0 20,0.5 --t-end 3000 --average-from 1000 --frame-every 10 --checkpoint-every 100
python $R --out $S/V20_L20 --L 20 --points 20,0 --t-end 3000 --average-from 1000 --frame-every 10 --checkpoint-every 100
python media/reproduction/gas_criterion.py $S/V20 $S/V20_L40 $S/V20_L20 --long '' --out $G/V20_psi --figure ''
#   (the two L = 80 runs of the stored file end at t = 4700 and 8700: written out from their last
#   checkpoints by the same commands with --t-end 1)

# psi of (20, 0) at L = 120 and 160 (results/gas_criterion/V20_psi_L120_160/)
python $R --out $S/V20_L120 --L 120 --points 20,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L120 --L 120 --points 20,0 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L160 --L 160 --points 20,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python media/reproduction/gas_criterion.py $S/V20_L120 $S/V20_L160 --long '' --out $G/V20_psi_L120_160 --figure ''

# the gas-like edge at L = 80 between V0 = 10 and 20, and (20, 0.1) at L = 120, to t = 2000
# (results/gas_criterion/psi_edge/)
python $R --out $S/V15_L80 --L 80 --points 15,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V15_L80 --L 80 --points 12.5,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V15_L80 --L 80 --points 15,0.1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V15_L80 --L 80 --points 17.5,0 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V15_L80_s1 --L 80 --points 15,0 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L80_s1 --L 80 --points 20,0.1 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L80_s1 --L 80 --points 20,0 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L80_s2 --L 80 --points 20,0.1 --seed 2 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L120b --L 120 --points 20,0.1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python media/reproduction/gas_criterion.py $S/V15_L80 $S/V15_L80_s1 $S/V20_L80_s1 $S/V20_L80_s2 $S/V20_L120b --long '' --out $G/psi_edge --figure ''

# (20, 0.1) at L = 120 (seeds 1, 2) and 160 (results/gas_criterion/psi_box_V20_0.1/)
python $R --out $S/V20_L120b_s1 --L 120 --points 20,0.1 --seed 1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L120b_s2 --L 120 --points 20,0.1 --seed 2 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python $R --out $S/V20_L160b --L 160 --points 20,0.1 --t-end 2000 --average-from 1000 --frame-every 10 --checkpoint-every 50
python media/reproduction/gas_criterion.py $S/V20_L120b_s1 $S/V20_L120b_s2 $S/V20_L160b --long '' --out $G/psi_box_V20_0.1 --figure ''

# (12.5, 0), (15, 0) (two seeds) and (15, 0.1) continued from copies of their t = 2000 checkpoints to
# t = 10^4 (results/gas_criterion/psi_edge_t10000/)
mkdir -p $S/V15_t10000 $S/V15_t10000b
cp $S/V15_L80/*V0=15.0_ar=0.0*ckpt* $S/V15_L80/*V0=12.5_ar=0.0*ckpt* $S/V15_t10000/ 2>/dev/null || true
cp $S/V15_L80/*V0=15.0_ar=0.1*ckpt* $S/V15_L80_s1/*V0=15.0_ar=0.0*ckpt* $S/V15_t10000b/ 2>/dev/null || true
python $R --out $S/V15_t10000 --L 80 --points 15,0 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python $R --out $S/V15_t10000 --L 80 --points 12.5,0 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python $R --out $S/V15_t10000b --L 80 --points 15,0.1 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python $R --out $S/V15_t10000b --L 80 --points 15,0 --seed 1 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
python media/reproduction/gas_criterion.py $S/V15_t10000 $S/V15_t10000b --long '' --out $G/psi_edge_t10000 --figure ''

# The rows V0 = 12.5, 15 and 17.5 at L = 80 from t = 0 to 10^4, one initial condition (seed) a point:
# 10-16 for V0 = 12.5 at a_y/a_x = 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 1; 17-22 for V0 = 15 at 0.2, 0.3,
# 0.5, 0.7, 0.85, 1; 23, 24 for V0 = 17.5 at 0, 0.1.  t10000_set DIR RESULTS POINT SEED [POINT SEED ...]
# runs its points (frames every 10 from t = 5000, checkpoints every 100), then analyses DIR into
# results/gas_criterion/RESULTS.
t10000_set() {
  local dir=$1 res=$2
  shift 2
  while [ $# -gt 0 ]; do
    python $R --out $dir --L 80 --points $1 --seed $2 --t-end 10000 --average-from 5000 --frame-every 10 --checkpoint-every 100
    shift 2
  done
  python media/reproduction/gas_criterion.py $dir --long '' --out $G/$res --figure ''
}
t10000_set $S/rows_t10000 psi_rows_t10000 15,0.2 17 15,1.0 22 15,0.3 18 15,0.5 19
t10000_set $S/rows_t10000b psi_rows_t10000b 15,0.7 20 15,0.85 21
t10000_set $S/rows_t10000c psi_rows_t10000c 12.5,0.1 10 12.5,1.0 16
t10000_set $S/rows_t10000d psi_rows_t10000d 12.5,0.7 14 12.5,0.85 15
t10000_set $S/edge_t10000b psi_edge_t10000b 17.5,0.0 23 17.5,0.1 24
t10000_set $S/rows_t10000e psi_rows_t10000e 12.5,0.2 11 12.5,0.3 12
t10000_set $S/rows_t10000f psi_rows_t10000f 12.5,0.5 13

# the figure of the psi line, from the stored results only
python media/reproduction/gas_psi_line.py
