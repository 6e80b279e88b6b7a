#!/bin/bash
# stop_overflow on generated designs (fixed at their reference macros) and the adaptec1-like design
# (the 0.07 baselines: benchmarks/results/placer_threads_curve_267406d.json, placer_threads_adaptec1_like_abab.json)
export FLOW_BENCHMARKS=../shared/benchmarks NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
cd "$(dirname "$0")/../../.."
for k in ${KNOBS:-stop_overflow=0.1}; do
for g in g10k g30k g100k; do
  f=benchmarks/results/fixed_screen/generated/$g.$k.json; [ -f $f ] && continue
  flow place runs/curve/designs/$g/$g.aux --fixed-macros runs/curve/designs/$g/$g.ref.pl --param $k --threads 1 --quiet --json --out /tmp/$g.$k.pl > $f.tmp && mv $f.tmp $f
done
f=benchmarks/results/fixed_screen/generated/a1.$k.json; [ -f $f ] || { flow place runs/bench/adaptec1_like/adaptec1_like.aux --param $k --threads 1 --quiet --json --out /tmp/a1.$k.pl > $f.tmp && mv $f.tmp $f; }
done
echo DONE
