# A helper for A/B timings on a GPU machine: source it, set S (arguments for every run) and R (the results
# folder), then  [VAR=VALUE ...] bench_run NAME ARGS...  for each variant, e.g.
#   S="--device cuda:0 --sizes 80" R=ab; mkdir -p $R; . benchmarks/bench_run.sh
#   bench_run graph --step-path graph; bench_run blocks --step-path blocks; cat $R/table.txt
# runs benchmarks/bench_engine.py $S ARGS --out $R/NAME (90 s at most; VAR=VALUE reach it as the
# environment), its log in $R/NAME.log, a failure in $R/failed.txt, its table rows prefixed by NAME in
# $R/table.txt.
bench_run() {
  local name=$1; shift
  timeout 90 python3 benchmarks/bench_engine.py $S "$@" --out $R/$name > $R/$name.log 2>&1 || echo "$name: rc $?" >> $R/failed.txt
  grep -hE "^(single|ensemble)" $R/$name.log | sed "s/^/$name  /" >> $R/table.txt
}
