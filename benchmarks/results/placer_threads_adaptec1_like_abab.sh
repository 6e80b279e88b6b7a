#!/bin/bash
# adaptec1-like fixed macros, flow place at 2, 1, 2, 1 threads one after the other (commit 267406d + the
# profile script), thread_ceiling.py before each run; then benchmarks/gp_thread_profile.py
# -> runs/s38/abab.txt, runs/s38/gp_prof_final.json
cd /work/main
export FLOW_BENCHMARKS=../shared/benchmarks
A=runs/bench/adaptec1_like/adaptec1_like.aux
for t in 2 1 2 1; do
  c=$(python3 benchmarks/thread_ceiling.py | python3 -c "import json,sys; print(json.load(sys.stdin)['wall_ratio'])")
  s=$(date +%s.%N)
  OMP_NUM_THREADS=$t flow place $A --threads $t --quiet --json --out runs/s38/abab_t$t.pl > runs/s38/abab_t$t.json
  e=$(date +%s.%N)
  echo "threads $t wall $(python3 -c "print(round($e-$s,1))") ceiling_before $c $(python3 -c "import json; r=json.load(open('runs/s38/abab_t$t.json')); print(r['hpwl'], r['times'])")" >> runs/s38/abab.txt
done
python3 benchmarks/gp_thread_profile.py $A --rounds 9 --json runs/s38/gp_prof_final.json > /dev/null
echo DONE >> runs/s38/abab.txt
