#!/bin/bash
# adaptec1-like fixed macros, flow place in both numberings at 2 then 1 threads, one after the other,
# thread_ceiling.py before each run; nothing else running
cd /work/main
export FLOW_BENCHMARKS=../shared/benchmarks
A=runs/bench/adaptec1_like/adaptec1_like.aux
for run in "2 design" "2 netlist" "1 design" "1 netlist"; do
  set -- $run
  t=$1; o=$2
  c=$(python3 benchmarks/thread_ceiling.py | python3 -c "import json,sys; print(json.load(sys.stdin)['wall_ratio'])")
  s=$(date +%s.%N)
  OMP_NUM_THREADS=$t flow place $A --threads $t --quiet --json --param node_order=$o --log runs/s40/whole_t${t}_$o.log --out runs/s40/whole_t${t}_$o.pl > runs/s40/whole_t${t}_$o.json
  e=$(date +%s.%N)
  echo "threads $t order $o wall $(python3 -c "print(round($e-$s,1))") ceiling_before $c $(python3 -c "import json; r=json.load(open('runs/s40/whole_t${t}_$o.json')); print(r['hpwl'], r['legal'], r['times'])")" >> runs/s40/whole.txt
done
echo DONE >> runs/s40/whole.txt
