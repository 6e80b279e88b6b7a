"""Time the macro legalizer on random overlapping macro sets (10, 100, 1000 macros).

    python benchmarks/bench_macro_legalizer.py [--sizes 10,100,1000] [--util 0.4] [--seeds 3] [--core 1000] [--stacked]

The macros of a set cover `util` of a square core of side `--core`, whatever their number: for
10,000 macros of the size the 1000-macro set has, pass --core 3162 (1000 * sqrt(10)). In the
default 1000 x 1000 core, 10,000 macros are held at synth's minimum size (15 x 12, two 10-unit rows
tall on the grid) and do not fit: the legalizer refuses the set. `s_*` are wall seconds, `cpu_s_mean`
the process's CPU seconds (steadier on a shared machine).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flow.macrolegal import legalize_macros
from flow.macrolegal.geometry import overlap_pairs
from flow.macrolegal.synth import random_macros


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="10,100,1000", help="comma-separated macro counts")
    ap.add_argument("--util", type=float, default=0.4, help="macro area / core area")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--core", type=float, default=1000.0, help="side of the square core")
    ap.add_argument("--stacked", action="store_true", help="every macro starts at the core centre")
    args = ap.parse_args()
    cols = ("macros", "util", "overlaps_in", "overlaps_out", "disp_total", "disp_max", "s_mean", "s_max", "cpu_s_mean")
    print(" ".join(f"{c:>12}" for c in cols))
    for n in (int(v) for v in args.sizes.split(",")):
        times, cpu, ins, outs, tot, mx = [], [], [], [], [], []
        for seed in range(args.seeds):
            d = random_macros(n, seed, args.util, core=args.core)
            if args.stacked:
                d.placement.x[:] = args.core / 2 - d.width / 2
                d.placement.y[:] = args.core / 2 - d.height / 2
            p = d.placement
            ins.append(len(overlap_pairs(p.x, p.y, d.width, d.height)[0]))
            t, c = time.perf_counter(), time.process_time()
            r = legalize_macros(d, p)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
            q = r.placement
            outs.append(len(overlap_pairs(q.x, q.y, d.width, d.height)[0]))
            tot.append(r.displacement_total)
            mx.append(r.displacement_max)
        vals = (n, args.util, np.mean(ins), max(outs), np.mean(tot), max(mx), np.mean(times), max(times), np.mean(cpu))
        print(" ".join(f"{v:>12.4g}" if isinstance(v, float) else f"{v:>12}" for v in vals))


if __name__ == "__main__":
    main()
