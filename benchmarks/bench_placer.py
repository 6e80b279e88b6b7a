"""Benchmark the built-in placer and DREAMPlace side by side (stored reference runs without an install).

    FLOW_BENCHMARKS=../shared/benchmarks python benchmarks/bench_placer.py [--mode fixed|mixed|both]
        [--designs ibm01,ibm02] [--generated small|adaptec1|none] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys

from flow.placer.bench import DESIGNS, run_generated_check, run_placer_bench

COLS = ("design", "mode", "reference", "hpwl", "dreamplace_hpwl", "hpwl_ratio", "legal", "dreamplace_legal",
        "macros_untouched", "wall_s", "cpu_s", "dreamplace_wall_s", "dreamplace_cpu_s", "wall_ratio", "cpu_ratio",
        "peak_mb", "dreamplace_peak_mb")


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else str(v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", choices=("fixed", "mixed", "both"), default="both")
    ap.add_argument("--designs", default=",".join(DESIGNS))
    ap.add_argument("--generated", choices=("none", "small", "adaptec1"), default="none")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    modes = ("fixed", "mixed") if a.mode == "both" else (a.mode,)
    rows: list[dict] = []
    print("\t".join(COLS), flush=True)
    for mode in modes:
        for design in a.designs.split(","):
            r = run_placer_bench([design], mode, seed=a.seed, device=a.device)[0]
            rows.append(r)
            print("\t".join(_fmt(r.get(c)) for c in COLS) + ("" if r.get("ok") else f"\tERROR {r.get('error')}"),
                  flush=True)
    gen = []
    if a.generated != "none":
        try:
            if a.generated == "small":
                gen = [run_generated_check(cells=2000, macros=10, pads=40, seed=s) for s in range(3)]
            else:
                from flow.bookshelf.locate import find_aux

                gen = [run_generated_check(like=find_aux("adaptec1"), log_path="adaptec1_like.place.log")]
        except ImportError as exc:
            print(f"generated-design check skipped: {exc}", file=sys.stderr)
        for g in gen:
            print(json.dumps(g), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "generated": gen}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
