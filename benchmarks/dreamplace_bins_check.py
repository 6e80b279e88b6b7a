"""DREAMPlace on one design with its macros fixed at a given density-grid size: the check behind the
adapter's bin rule (flow/dreamplace/params.py) at 1M cells. Prints and writes one JSON record.

    flow generate --out runs/curve/designs/g1m --cells 1000000 --macros 20 --seed 0 --name g1m
    python benchmarks/dreamplace_bins_check.py runs/curve/designs/g1m/g1m.aux --bins 1024 --out runs/dp1m/bins1024.json

The macros are the generator's reference ones (`<name>.ref.pl`, as the cost curve keeps them), one thread,
seed 0; CPU is the DREAMPlace child process's user + system time.
"""

from __future__ import annotations

import argparse
import json
import resource
import time
from pathlib import Path

from flow.bookshelf import read_design, read_placement
from flow.dreamplace import run_dreamplace
from flow.metrics import hpwl


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("aux", type=Path)
    ap.add_argument("--bins", type=int, required=True)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    d = read_design(a.aux)
    ref = read_placement(a.aux.with_name(f"{d.name}.ref.pl"), d)
    p, m = d.placement.copy(), d.macro_mask
    p.x[m], p.y[m], p.orient[m] = ref.x[m], ref.y[m], ref.orient[m]
    t0 = time.perf_counter()
    res = run_dreamplace(d, p, fixed=d.fixed | m, work_dir=a.out.parent / f"work{a.bins}", seed=0, device="cpu",
                         timeout=7200, overrides={"num_bins_x": a.bins, "num_bins_y": a.bins, "num_threads": 1})
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = round(time.perf_counter() - t0, 1)
    row = {"design": d.name, "bins": a.bins, "hpwl": hpwl(d, res.placement), "wall_s": wall,
           "cpu_s": round(used.ru_utime + used.ru_stime, 1), "peak_mb": round(used.ru_maxrss / 1024, 1)}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(row, indent=1) + "\n")
    print(json.dumps(row))


if __name__ == "__main__":
    main()
