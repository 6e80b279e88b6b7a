"""The placers' cost curve: synthetic designs from 10k to 2M cells, the built-in placer and DREAMPlace side
by side on each (fixed mode: the generator's reference macros kept), time and peak memory per size.

    FLOW_BENCHMARKS=../shared/benchmarks python benchmarks/bench_placer_curve.py \
        [--sizes 10000,30000,100000,300000,1000000,2000000] [--aux OTHER.aux ...] [--macros 20] \
        [--placers builtin,dreamplace] [--threads 1,2] [--work runs/curve]
        [--json benchmarks/results/placer_cost_curve.json]

Each size's design is generated once under --work (`flow generate --cells N --macros M --seed 0 --name gN`);
`--aux` adds designs given as files (e.g. the bigblue4-scale one of `flow bench --suite io --large`), whose
generator reference macros (`<name>.ref.pl`) are kept fixed likewise. Resumable: every finished (design,
placer) run is written to the JSON at once and skipped when the command runs again, so after a crash (or
with another --placers) the same command goes on where it stopped. The exponent of CPU time (and memory) in
the cell count is the least-squares slope of log(cost) on log(cells) over the finished runs (1-thread runs).
`--threads 1,2` runs each (design, placer) at each count (`flow place --threads N`, DREAMPlace's num_threads
the same); `thread_speedup` is then each design's 1-thread wall time over its N-thread one, per placer (runs
recorded before threads existed count as 1 thread).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

from flow.bookshelf.text import atomic_write_text
from flow.errors import FlowError
from flow.placer.bench import run_one

SIZES = "10000,30000,100000,300000,1000000,2000000"


def label(cells: int) -> str:
    return f"g{cells // 1000}k" if cells < 1_000_000 else f"g{cells / 1e6:g}m"


def ensure_design(work: Path, cells: int, macros: int) -> Path:
    """The generated design of `cells` cells under `work` (made once, in a child process)."""
    name = label(cells)
    aux = work / name / f"{name}.aux"
    if not (aux.exists() and aux.with_name(f"{name}.ref.pl").exists()):
        cmd = [sys.executable, "-m", "flow.cli", "generate", "--out", str(aux.parent), "--cells", str(cells),
               "--macros", str(macros), "--seed", "0", "--name", name]
        subprocess.run(cmd, check=True)
    return aux


def slope(points: list[tuple[float, float]]) -> float | None:
    """Least-squares slope of log(y) on log(x)."""
    pts = [(math.log(x), math.log(y)) for x, y in points if x > 0 and y and y > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    den = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / den if den else None


def exponents(runs: list[dict]) -> dict:
    """Cost exponents in the cell count over the finished runs, per placer and measure."""
    out = {}
    for who in ("builtin", "dreamplace"):
        for key in ("cpu_s", "peak_mb"):
            pts = [(r["cells"], r.get(key)) for r in runs if r.get("ok") and r["placer"] == who
                   and r.get("threads", 1) == 1]
            out[f"{who}_{key}"] = slope(pts)
    return out


def run_key(r: dict) -> tuple[str, str, int]:
    return r["design"], r["placer"], int(r.get("threads", 1))


def side_by_side(runs: list[dict]) -> list[dict]:
    """One row per (design, threads) with both placers finished: the ratios built-in / DREAMPlace."""
    by = {run_key(r): r for r in runs}
    rows = []
    for (name, who, n), b in sorted(by.items(), key=lambda kv: (kv[1]["cells"], kv[0][2])):
        dp = by.get((name, "dreamplace", n))
        if who == "builtin" and dp is not None and b.get("ok") and dp.get("ok"):
            rows.append({"design": name, "threads": n, "cells": b["cells"], "pins": b.get("pins"),
                         "hpwl_ratio": round(b["hpwl"] / dp["hpwl"], 4),
                         "cpu_ratio": round(b["cpu_s"] / max(dp["cpu_s"], 1e-9), 2),
                         "memory_ratio": round(b["peak_mb"] / dp["peak_mb"], 2) if b.get("peak_mb") and
                         dp.get("peak_mb") else None})
    return rows


def thread_speedup(runs: list[dict]) -> list[dict]:
    """Per (design, placer, N > 1): wall and CPU seconds at 1 thread over N threads, and whether the
    placement's HPWL is the same."""
    by = {run_key(r): r for r in runs if r.get("ok")}
    rows = []
    for (name, who, n), r in sorted(by.items(), key=lambda kv: (kv[1]["cells"], kv[0][1], kv[0][2])):
        one = by.get((name, who, 1))
        if n > 1 and one is not None:
            rows.append({"design": name, "placer": who, "threads": n, "cells": r["cells"],
                         "wall_1": one["wall_s"], "wall_n": r["wall_s"],
                         "wall_ratio": round(r["wall_s"] / max(one["wall_s"], 1e-9), 3),
                         "speedup": round(one["wall_s"] / max(r["wall_s"], 1e-9), 2),
                         "same_hpwl": one.get("hpwl") == r.get("hpwl")})
    return rows


def kernels_used(cells: int) -> str:
    """The built-in placer's kernels for a design of `cells` movable cells (PlacerParams.kernels 'auto')."""
    from flow.placer.wirelength import AUTO_NUMBA_DP_CELLS, check_kernel

    gp = check_kernel("auto", "cpu", cells)
    dp = check_kernel("auto", "cpu", cells, AUTO_NUMBA_DP_CELLS).replace("torch", "numpy")
    return f"{gp} in global placement, {dp} in detailed placement"


def record(out: Path, row: dict) -> dict:
    """Add `row` to the JSON at `out` (re-read first, so runs written meanwhile are kept); the summary
    figures are recomputed. Returns the new content."""
    done = json.loads(out.read_text()) if out.exists() else {"runs": []}
    runs = [r for r in done["runs"] if run_key(r) != run_key(row)] + [row]
    done["runs"] = sorted(runs, key=lambda r: (r["cells"], r["placer"], r.get("threads", 1)))
    done["exponents"] = exponents(done["runs"])
    done["side_by_side"] = side_by_side(done["runs"])
    done["thread_speedup"] = thread_speedup(done["runs"])
    atomic_write_text(out, json.dumps(done, indent=2) + "\n")
    return done


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=SIZES, help="comma-separated cell counts ('' for none)")
    ap.add_argument("--aux", action="append", default=[], help="a design file to add (repeatable)")
    ap.add_argument("--macros", type=int, default=20)
    ap.add_argument("--placers", default="builtin,dreamplace", help="which placers, in this order")
    ap.add_argument("--threads", default="1", help="comma-separated thread counts, each run at every one")
    ap.add_argument("--work", default="runs/curve")
    ap.add_argument("--json", default="benchmarks/results/placer_cost_curve.json")
    a = ap.parse_args(argv)
    work, out = Path(a.work), Path(a.json)
    done = json.loads(out.read_text()) if out.exists() else {"runs": []}
    have = {run_key(r) for r in done["runs"]}
    designs = [ensure_design(work / "designs", int(v), a.macros) for v in a.sizes.split(",") if v.strip()]
    designs += [Path(p) for p in a.aux]
    counts = [int(t) for t in a.threads.split(",") if t.strip()]
    for aux in designs:
        todo = [(who, n) for who in a.placers.split(",") for n in counts if (aux.stem, who, n) not in have]
        if not todo:
            print(f"{aux.stem}: already in {out}", flush=True)
            continue
        for who, n in todo:
            row = run_one(str(aux), "fixed", placer=who, work=work / "placer" / aux.stem, refs={}, threads=n)
            row["design"] = aux.stem
            if who == "builtin":
                row["kernels"] = kernels_used(row["cells"])
            done = record(out, row)
            print(json.dumps(row), flush=True)
    print(json.dumps(done.get("exponents", {})), flush=True)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except FlowError as e:  # a bad input or a failed run: its message, not a traceback
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
