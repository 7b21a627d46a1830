#!/usr/bin/env bash
# The GPU runs that issue 16's items 3-6 wait for, all at once on one card (they share it):
#   the L = 80 diagram, each point its own initial condition, seed 2 and then seed 3 (64 points each,
#   t = 10^4, energy balance and kappa in every point file), the diagram to V0 = 20 (24 points), and the frames
#   of the t = 10^4 movies of the Fig. 2 and Fig. 5 points.
#   export PYTHONPATH=/tmp/site:$PWD; bash media/reproduction/run_issue16_gpu.sh OUTDIR
# Expected time: (128 + 24) x 6400 particles x 10^7 steps at the graph path's ~1.3e10 particle-steps/s
# (H100) is ~12.5 minutes, more than a device call's 10: start it in the background
# (setsid nohup bash media/reproduction/run_issue16_gpu.sh /tmp/i16 > /tmp/i16.out 2>&1 &) and collect
# it in a later call on the same warm machine; WARPLANE_STEP_PATH=blocks once benchmarks/blocks_check.sh
# has passed.  A sweep that is stopped resumes from its batch checkpoint when the same command runs again.  Then, on
# any machine: pack OUTDIR/diagram_pp_t10000 with OUTDIR/diagram_pp_t10000_seed3, and OUTDIR/diagram_gas_t10000, into
# results/ (media/reproduction/pack_sweep.py DIR... --out results/NAME) and run
#   python media/reproduction/diagram_by_phase.py             # energy balance and kappa by phase
#   python media/reproduction/make_fig4_paper_style.py        # Fig. 4 with 4 seeds a point
#   python media/reproduction/make_movies_t10000.py OUTDIR/movie --out media
set -uo pipefail
export PYTHONUNBUFFERED=1
out=${1:?usage: run_issue16_gpu.sh OUTDIR}
mkdir -p "$out"
run() { local tag=$1; shift; ( t0=$(date +%s); "$@" > "$out/$tag.log" 2>&1; echo "rc $? wall $(( $(date +%s) - t0 )) s" >> "$out/$tag.log" ) & sleep 4; }
sw=media/reproduction/sweeps
run diagram_pp bash -c "python3 -m warplane.cli sweep $sw/diagram_pp_t10000.toml --out $out/diagram_pp_t10000 --quiet && \
  python3 -m warplane.cli sweep $sw/diagram_pp_t10000_seed3.toml --out $out/diagram_pp_t10000_seed3 --quiet"
run gas python3 -m warplane.cli sweep media/reproduction/sweeps/diagram_gas_t10000.toml --out "$out/diagram_gas_t10000" --quiet
run movie python3 media/reproduction/run_movie_frames.py --out "$out/movie"
wait
for t in diagram_pp gas movie; do echo "$t: $(tail -n 1 "$out/$t.log")"; done
