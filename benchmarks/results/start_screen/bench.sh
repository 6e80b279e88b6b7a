#!/bin/sh
# issue 21: collapsed start + hedge first (commit 21a4fce), built-in protocol, 2 Dask workers of one thread;
# guidance-only copied from runs/bench36 (its code path is unchanged)
export FLOW_BENCHMARKS=../shared/benchmarks NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
cd /work/main
date
macrodiff bench --designs ibm01,ibm02,ibm03,ibm04,ibm06 --seeds 5 --mixed-seeds 5 \
    --columns macrodiff,mixed --jobs 2 --runs runs/bench37 --out runs/bench37/main.csv
date
macrodiff bench --designs runs/gen/g20k/g20k.aux,runs/gen/g40k/g40k.aux,runs/gen/g60k/g60k.aux --seeds 5 \
    --mixed-seeds 5 --columns macrodiff,mixed --jobs 2 --runs runs/bench37gen --out runs/bench37gen/main.csv
date
flow run ibm06 --method macrodiff@model2 --method-option centre_candidates=0 --seeds 5 --jobs 2 --placer builtin \
    --no-plots --out runs/bench37
date
for g in g20k g40k g60k; do
  flow run runs/gen/$g/$g.aux --method macrodiff@model2 --method-option centre_candidates=0 --seeds 5 --jobs 2 \
      --placer builtin --no-plots --out runs/bench37gen
  date
done
echo DONE
