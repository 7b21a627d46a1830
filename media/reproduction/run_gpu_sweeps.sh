#!/usr/bin/env bash
# The diagram's GPU sweeps beyond seeds 0-2, on one GPU, started and collected in steps, for a machine
# that is lent for short calls (each call at most ~10 minutes, the machine possibly taken back between
# calls):
#   diagram_gas_t10000       the diagram to V0 = 20 (24 points in batches of 8; ~150 s a batch on an
#                            H100 or H200)
#   diagram_pp_t10000_seed3  the L = 80 diagram's fourth seed (64 points, t = 10^4; 402 s alone on an H200)
#   arrest_size_V{4,5}_t10000, arrest_size_L226_V{4,5}_t10000, box_L{120,160}_V{4,5}_t10000_seeds8,
#   arrest_L40_t2000, gas_L{320,640}_t5000   arrest against the box and the gas edge at L = 320 and 640
#                            (NAMES="..."; packed by `post` under results/, see arrest_size.py)
# Both are stored in media/reproduction/results/.  `start` copies the stored points of a sweep (the gas
# sweep, the box-size arrest sweeps) into the new sweep directory, so that the sweep skips them (run
# again, it finds nothing left to do), and `post` appends new points to them.
#
#   bash media/reproduction/run_gpu_sweeps.sh start OUTDIR && \
#     bash media/reproduction/run_gpu_sweeps.sh collect OUTDIR 540     # in the same call (below)
#   NAMES="diagram_gas_t10000 diagram_pp_t10000_seed3" SEQUENTIAL=1 bash ... start OUTDIR   # one after the other
#   bash media/reproduction/run_gpu_sweeps.sh collect OUTDIR SECONDS   # waits <= SECONDS or until a sweep
#                                                                    # ends, packs what exists (the sweeps
#                                                                    # `start` ran there, or NAMES)
#   bash media/reproduction/run_gpu_sweeps.sh post    TGZ...           # any machine: results/, figures, tables
#
# `start` returns at once and runs the sweeps in the background; where a background job does not
# outlive the call that started it, `collect` must follow in the same call, and what a call cannot
# finish resumes from the checkpoints `collect` packed.  `collect` packs every finished batch each
# time, one tarball per sweep under $OUT, with the batch checkpoints (both sweeps write one every
# t = 1000) in a tarball of their own: on a new machine, unpack it and `start` again with the same
# OUTDIR to resume the batch.
set -uo pipefail
export PYTHONUNBUFFERED=1
mode=${1:?usage: run_gpu_sweeps.sh start|collect|post ...}
shift
sw=media/reproduction/sweeps
names=${NAMES:-diagram_gas_t10000}

case $mode in
start)
  out=${1:?usage: run_gpu_sweeps.sh start OUTDIR}
  mkdir -p "$out"
  # a sweep with stored points (the gas sweep, the box-size arrest sweeps) goes on from them: they are skipped
  for n in $names; do
    case $n in
      arrest_size_*) g=media/reproduction/results/arrest_size_t10000/$n ;;
      box_L*) g=media/reproduction/results/${n%%_V*}_t10000/$n ;;
      *) g=media/reproduction/results/$n ;;
    esac
    [ -f "$g/points.json" ] || g=media/reproduction/results/$n/$n
    if [ ! -e "$out/$n" ] && [ -f "$g/points.json" ]; then
      python3 media/reproduction/stored.py unpack "$g" "$out/$n" > /dev/null
      rm -f "$out/$n/series.npz"
      mv "$out/$n/$n.toml" "$out/$n/sweep.toml"
    fi
  done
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
  out=${1:?usage: run_gpu_sweeps.sh collect OUTDIR SECONDS}
  # the sweeps `start` ran in OUTDIR, or NAMES where given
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
  [ $# -gt 0 ] || { echo "usage: run_gpu_sweeps.sh post TGZ..." >&2; exit 2; }
  tmp=$(mktemp -d)
  for t in "$@"; do tar xzf "$t" -C "$tmp"; done
  R=media/reproduction
  if ls "$tmp"/diagram_pp_t10000_seed3/points/*.json > /dev/null 2>&1; then
    # seed 3 joins the stored seed 2
    python3 $R/pack_sweep.py "$tmp/diagram_pp_t10000_seed3" --out $R/results/diagram_pp_t10000 --append
  fi
  if ls "$tmp"/diagram_gas_t10000/points/*.json > /dev/null 2>&1; then
    g=$R/results/diagram_gas_t10000
    if [ -f $g/points.json ]; then
      # the stored points were copied in by `start` and skipped (no series of theirs here): the new ones join them
      for k in $(python3 -c "import json, sys; print(' '.join(r['key'] for r in json.load(open(sys.argv[1]))))" $g/points.json); do
        rm -f "$tmp/diagram_gas_t10000/points/$k.json"
      done
      if ls "$tmp"/diagram_gas_t10000/points/*.json > /dev/null 2>&1; then
        python3 $R/pack_sweep.py "$tmp/diagram_gas_t10000" --out $g --append
      else
        echo "diagram_gas_t10000: no point beyond the stored ones"
      fi
    else
      python3 $R/pack_sweep.py "$tmp/diagram_gas_t10000" --out $g
    fi
  fi
  # the box-size sweeps (arrest_size.py, the gas edge at L = 320): packed, or appended to what is stored
  for d in "$tmp"/arrest_size_* "$tmp"/arrest_L40_t2000 "$tmp"/gas_L*_t5000 "$tmp"/box_L*_seeds8; do
    n=$(basename "$d")
    ls "$tmp/$n"/points/*.json > /dev/null 2>&1 || continue
    case $n in
      arrest_size_*) dst=$R/results/arrest_size_t10000/$n ;;
      box_L*) dst=$R/results/${n%%_V*}_t10000/$n ;;      # beside seeds 0-7 of the same box
      *) dst=$R/results/$n/$n ;;
    esac
    if [ -f "$dst/points.json" ]; then
      for k in $(python3 -c "import json, sys; print(' '.join(r['key'] for r in json.load(open(sys.argv[1]))))" "$dst/points.json"); do
        rm -f "$tmp/$n/points/$k.json"
      done
      ls "$tmp/$n"/points/*.json > /dev/null 2>&1 && python3 $R/pack_sweep.py "$tmp/$n" --out "$dst" --every 10 --append
    else
      python3 $R/pack_sweep.py "$tmp/$n" --out "$dst" --every 10
    fi
  done
  python3 $R/diagram_by_phase.py --json $R/results/diagram_by_phase.json --points-json $R/results/diagram_by_phase_runs.json
  python3 $R/make_fig4_paper_style.py
  # palette PNGs, as media/README.md's Size rule asks (a quarter of the size)
  python3 media/palette_png.py $R/diagram_by_phase.png $R/fig4_paper_style.png
  rm -rf "$tmp"
  ;;
*)
  echo "run_gpu_sweeps.sh: mode must be start, collect or post, got '$mode'" >&2; exit 2 ;;
esac
