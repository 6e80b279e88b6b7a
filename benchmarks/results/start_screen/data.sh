#!/bin/bash
# expert iteration round 2's data (resumable: the dataset build skips variants already on disk)
set -e
export FLOW_BENCHMARKS=../shared/benchmarks NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
cd /work/main
macrodiff dataset build --designs synthetic --variants 300 --out data/synth
macrodiff dataset build --designs ibm01,ibm02,ibm03,ibm04 --variants 16 --reference placer \
    --placer-params '{"detailed": false}' --jobs 1 --out data/iccad_mixed2
for s in 201 202 203 204 205 206; do
  n=$(( (s - 200) * 5000 + 5000 )); m=$(( 15 + (s - 200) * 7 ))
  [ -f runs/gen/t$s/t$s.aux ] || flow generate --out runs/gen/t$s --cells $n --macros $m --pads 120 --seed $s --name t$s
done
macrodiff dataset build --designs $(ls runs/gen/t20*/t*.aux | paste -sd,) --variants 4 --reference placer \
    --placer-params '{"detailed": false}' --jobs 1 --out data/gen_mixed
echo DONE
