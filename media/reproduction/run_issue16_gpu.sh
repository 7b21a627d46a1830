#!/usr/bin/env bash
# The GPU runs of issue 16 (items 3 and 5), all stored; kept to run them again elsewhere:
#   diagram_gas_t10000       the diagram to V0 = 20 (24 points in batches of 8): stored (V0 = 20: H100,
#                            2026-12-17, 153.5 s; V0 = 15 and 12.5: H200, 2026-12-24, 160 + 142 s in one call)
#   diagram_pp_t10000_seed3  the L = 80 diagram's fourth seed (64 points, t = 10^4): stored
#                            (H200, 2026-12-24, 402 s alone); give NAMES to run it again elsewhere
# (Seed 2, diagram_pp_t10000, is stored: H200, 2026-12-17. The movies are made: on the CPU. The gas
# sweep is stored: `start` copies its point files into the new sweep directory, so that the sweep skips
# them (run again, it finds nothing left to do), and `post` appends new points to them.)
#
#   export PYTHONPATH=/tmp/site:$PWD
#   bash media/reproduction/run_issue16_gpu.sh start OUTDIR && \
#     bash media/reproduction/run_issue16_gpu.sh collect OUTDIR 540     # IN THE SAME device call (below)
#   NAMES="diagram_gas_t10000 diagram_pp_t10000_seed3" SEQUENTIAL=1 bash ... start OUTDIR   # one after the other
#   bash media/reproduction/run_issue16_gpu.sh collect OUTDIR SECONDS   # waits <= SECONDS or until a sweep
#                                                                     # ends, packs what exists (the sweeps
#                                                                     # `start` ran there, or NAMES)
#   bash media/reproduction/run_issue16_gpu.sh post    TGZ...           # any machine: results/, figures, tables
#
# `start` returns at once and runs the sweeps in the background, but **a background job does not outlive
# its device call** (2026-12-24: the gas sweep queued behind the diagram was gone at the next call, its
# V0 = 15 batch at t = 8000 of 10^4), so `collect` must follow in the same call, and what a call cannot
# finish resumes only from the checkpoints `collect` packed.
# Times on an H200: the 64-point diagram alone 402 s (2026-12-24), 561 s beside two other sweeps
# (2026-12-17); the gas sweep's one batch of 24 had not finished after 19 minutes (hence batches of 8,
# 153.5 s each on an H100). A device call lasts at most 10 minutes and a machine may be taken back
# between calls, so `collect` packs every finished batch each
# time, one tarball per sweep under $OUT (a device call returns files up to ~10 MB each; one 17 MB
# tarball did not come back), with the batch checkpoints (both sweeps write one every t = 1000) in a
# tarball of their own: after a lost
# machine, unpack it on the next one and `start` again with the same OUTDIR to resume the batch.
set -uo pipefail
export PYTHONUNBUFFERED=1
mode=${1:?usage: run_issue16_gpu.sh start|collect|post ...}
shift
sw=media/reproduction/sweeps
names=${NAMES:-diagram_gas_t10000}

case $mode in
start)
  out=${1:?usage: run_issue16_gpu.sh start OUTDIR}
  mkdir -p "$out"
  # the gas sweep goes on from its stored V0 = 20 batch (H100, 2026-12-17): those 8 points are skipped
  g=media/reproduction/results/diagram_gas_t10000
  if [[ " $names " == *" diagram_gas_t10000 "* ]] && [ ! -e "$out/diagram_gas_t10000" ] \
      && ls $g/points/*.json > /dev/null 2>&1; then
    mkdir -p "$out/diagram_gas_t10000/points"
    cp $g/diagram_gas_t10000.toml "$out/diagram_gas_t10000/sweep.toml"
    cp $g/points/*.json "$out/diagram_gas_t10000/points/"
  fi
  one() { t0=$(date +%s); python3 -m warplane.cli sweep "$sw/$1.toml" --out "$out/$1" --quiet > "$out/$1.log" 2>&1
          echo "rc $? wall $(( $(date +%s) - t0 )) s" >> "$out/$1.log"; }
  if [ -n "${SEQUENTIAL:-}" ]; then   # one after the other, in the order given (the first finishes soonest)
    ( for n in $names; do one "$n"; done ) < /dev/null > /dev/null 2>&1 &
    disown
  else
    for n in $names; do
      ( one "$n" ) < /dev/null > /dev/null 2>&1 &
      disown
      sleep 2
    done
  fi
  echo "$names" > "$out/names"   # what `collect` waits for and packs unless NAMES says otherwise
  echo "started: $names in $out"
  ;;
collect)
  out=${1:?usage: run_issue16_gpu.sh collect OUTDIR SECONDS}
  # the sweeps `start` ran in OUTDIR (2026-12-24: a collect without NAMES waited out its time for the
  # default sweep while the started one had finished), NAMES where given
  [ -z "${NAMES:-}" ] && [ -s "$out/names" ] && names=$(cat "$out/names")
  end=$(( $(date +%s) + ${2:-300} ))
  dest=${OUT:-.}
  n_done() { local k=0; for n in $names; do grep -q "^rc " "$out/$n.log" 2>/dev/null && k=$((k + 1)); done; echo $k; }
  # wait until a sweep finishes (then its results travel back at once), all have, or SECONDS pass
  first=$(n_done)
  while [ "$(n_done)" -eq "$first" ] && [ "$first" -lt $(echo $names | wc -w) ] && [ "$(date +%s)" -lt $end ]; do
    sleep 5
  done
  for n in $names; do
    echo "$n: $(ls "$out/$n/points" 2>/dev/null | grep -c '\.json$') point files; $(tail -n 1 "$out/$n.log" 2>/dev/null)"
    [ -d "$out/$n" ] || continue
    tar czf "$dest/$n.tgz" -C "$out" --exclude='*checkpoint*' --exclude='*.ckpt*' "$n" "$n.log"
    ck=$(cd "$out" && find "$n" \( -name '*checkpoint*' -o -name '*.ckpt*' \) 2>/dev/null)
    [ -n "$ck" ] && (cd "$out" && tar czf "$dest/$n-checkpoints.tgz" $ck)
  done
  ls -la "$dest"/*.tgz 2>/dev/null
  nvidia-smi --query-gpu=name,utilization.gpu,memory.used --format=csv,noheader 2>/dev/null
  ;;
post)
  [ $# -gt 0 ] || { echo "usage: run_issue16_gpu.sh post TGZ..." >&2; exit 2; }
  tmp=$(mktemp -d)
  for t in "$@"; do tar xzf "$t" -C "$tmp"; done
  R=media/reproduction
  if ls "$tmp"/diagram_pp_t10000_seed3/points/*.json > /dev/null 2>&1; then
    # seed 3 joins the stored seed 2
    python3 $R/pack_sweep.py "$tmp/diagram_pp_t10000_seed3" --out $R/results/diagram_pp_t10000 --append
  fi
  if ls "$tmp"/diagram_gas_t10000/points/*.json > /dev/null 2>&1; then
    g=$R/results/diagram_gas_t10000
    if ls $g/points/*.json > /dev/null 2>&1; then
      # the stored points were copied in by `start` and skipped (no series of theirs here): the new ones join them
      for f in $g/points/*.json; do rm -f "$tmp/diagram_gas_t10000/points/$(basename "$f")"; done
      if ls "$tmp"/diagram_gas_t10000/points/*.json > /dev/null 2>&1; then
        python3 $R/pack_sweep.py "$tmp/diagram_gas_t10000" --out $g --append
      else
        echo "diagram_gas_t10000: no point beyond the stored ones"
      fi
    else
      python3 $R/pack_sweep.py "$tmp/diagram_gas_t10000" --out $g
    fi
  fi
  python3 $R/diagram_by_phase.py --json $R/results/diagram_by_phase.json --points-json $R/results/diagram_by_phase_runs.json
  python3 $R/make_fig4_paper_style.py
  # palette PNGs, as media/README.md's Size rule asks (a quarter of the size)
  python3 media/palette_png.py $R/diagram_by_phase.png $R/fig4_paper_style.png
  rm -rf "$tmp"
  ;;
*)
  echo "run_issue16_gpu.sh: mode must be start, collect or post, got '$mode'" >&2; exit 2 ;;
esac
