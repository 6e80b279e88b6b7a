#!/bin/bash
# The placer's knobs on ICCAD04, one at a time (2026-12-25, issue 25): `flow place` at 1 thread, fixed macros at
# DREAMPlace's stored macros (the placer bench's fixed mode) or --mixed; one JSON per design, knob, seed.
#   MODE=fixed|mixed DESIGNS="ibm02" KNOBS="macro_halo=0.1 stop_overflow=0.1+dp_min_gain=0" SEEDS="0 1" screen.sh
# (a knob list joins several --param with '+'); resumable: a finished JSON is not run again.
export FLOW_BENCHMARKS=../shared/benchmarks NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
cd "$(dirname "$0")/../../.."
MODE=${MODE:-fixed}
R=../shared/reference/dreamplace-iccad04
OUT=benchmarks/results/fixed_screen/$MODE
WORK=${WORK:-/tmp/fixed_screen}
mkdir -p $OUT $WORK
for d in ${DESIGNS:-ibm02}; do for k in ${KNOBS:-macro_halo=0.25}; do for s in ${SEEDS:-0 1}; do
  f=$OUT/$d.$k.$s.json; [ -f $f ] && continue
  if [ $MODE = fixed ]; then how="--fixed-macros $R/$d.macros.pl"; else how=--mixed; fi
  flow place $d $how $(echo $k | sed "s/+/ --param /g; s/^/--param /") --seed $s --threads 1 --quiet --json \
    --out $WORK/$d.$k.$s.pl > $f.tmp && mv $f.tmp $f
done; done; done
