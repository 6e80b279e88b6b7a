#!/bin/bash
# The density solve on scipy.fft's own workers (worktree /work/wt-fft) against today's fixed blocks on the
# Python pool (/work/main): the solve alone, then adaptec1-like whole runs alternating; nothing else running
export FLOW_BENCHMARKS=/work/shared/benchmarks
R=/work/main/runs/s41
A=/work/main/runs/bench/adaptec1_like/adaptec1_like.aux
cd /work/main && python3 runs/s41/solve_workers.py --time --bins 256,512,1024 > $R/fft_solve.txt 2>&1
cd /work/wt-fft && python3 -m flow.cli place ibm01 --threads 2 --quiet --out /tmp/wt_ibm01.pl > /dev/null 2>&1
cd /work/main && python3 -m flow.cli place ibm01 --threads 2 --quiet --out /tmp/main_ibm01.pl > /dev/null 2>&1
for run in "main 2 a" "wt 2 a" "wt 1 a" "main 1 a" "wt 2 b" "main 2 b"; do
  set -- $run
  where=$1; t=$2; n=ab_${1}_t${t}_$3
  if [ $where = wt ]; then cd /work/wt-fft; else cd /work/main; fi
  c=$(python3 /work/main/benchmarks/thread_ceiling.py | python3 -c "import json,sys; print(json.load(sys.stdin)['wall_ratio'])")
  s=$(date +%s.%N)
  OMP_NUM_THREADS=$t python3 -m flow.cli place $A --seed 0 --threads $t --quiet --json --log $R/$n.log --out $R/$n.pl > $R/$n.json
  e=$(date +%s.%N)
  echo "$n wall $(python3 -c "print(round($e-$s,1))") ceiling_before $c $(python3 -c "import json; r=json.load(open('$R/$n.json')); print(r['hpwl'], r['legal'], r['times'])")" >> $R/fft_ab.txt
done
echo DONE >> $R/fft_ab.txt
