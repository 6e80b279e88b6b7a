"""HPWL and RUDY congestion side by side for every finished seed of a runs folder: one row per
(design, method, seed) from its 04-final.pl (congestion recomputed with today's flow.metrics.congestion, so
seeds evaluated before congestion existed count too), and a summary of mean / std per design and method.

    python benchmarks/congestion_table.py --runs runs/bench21 --designs ibm01,ibm02,ibm03,ibm04,ibm06 \
        --out benchmarks/results/congestion_iccad04
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from flow.bookshelf import read_placement
from flow.bookshelf.locate import load_design
from flow.metrics.congestion import congestion
from flow.stages.manifest import read_metrics

KEYS = ("ace_0_5", "ace_1", "ace_2", "ace_5", "ace_10", "peak", "overflow", "overflow_gcells_pct")


def seed_rows(runs: Path, designs: list[str], benchmarks: str | None) -> list[dict]:
    rows = []
    for name in designs:
        design = load_design(name, benchmarks)
        for method_dir in sorted(p for p in (runs / name).iterdir() if p.is_dir() and not p.name.startswith("_")):
            for seed_dir in sorted(method_dir.glob("seed*")):
                met = read_metrics(seed_dir / "metrics.json")
                final = seed_dir / "04-final.pl"
                if met.get("status") != "ok" or not final.is_file():
                    continue
                c = congestion(design, read_placement(final, design))
                method = "chipdiffusion" if method_dir.name == f"pl-{name}.macros" else method_dir.name
                rows.append({"design": name, "method": method, "seed": int(seed_dir.name[4:]),
                             "hpwl": met["hpwl"], "legal": met.get("legal"), **{k: c[k] for k in KEYS}})
    return rows


def summary(df: pd.DataFrame) -> pd.DataFrame:
    g = df.groupby(["design", "method"], sort=False)
    out = g.agg(n=("seed", "size"), hpwl_mean=("hpwl", "mean"), hpwl_std=("hpwl", "std"),
                ace_10_mean=("ace_10", "mean"), ace_10_std=("ace_10", "std"), peak_mean=("peak", "mean"),
                overflow_gcells_pct_mean=("overflow_gcells_pct", "mean")).reset_index()
    return out


def markdown(s: pd.DataFrame) -> str:
    methods = list(dict.fromkeys(s["method"]))
    head = "| design | " + " | ".join(methods) + " |\n|---|" + "---|" * len(methods) + "\n"
    lines = []
    for d, g in s.groupby("design", sort=False):
        g = g.set_index("method")
        cells = []
        for m in methods:
            if m not in g.index:
                cells.append("-")
                continue
            r = g.loc[m]
            cells.append(f"{r.hpwl_mean / 1e6:.3f} ± {0 if np.isnan(r.hpwl_std) else r.hpwl_std / 1e6:.3f} / "
                         f"{r.ace_10_mean:.4f} ± {0 if np.isnan(r.ace_10_std) else r.ace_10_std:.4f} (n={r.n})")
        lines.append(f"| {d} | " + " | ".join(cells) + " |")
    return ("HPWL x1e6 mean ± std / top-10 % ACE mean ± std (RUDY, 20 tracks per row height, macros block 50 %)\n\n"
            + head + "\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", required=True, type=Path)
    ap.add_argument("--designs", required=True)
    ap.add_argument("--benchmarks", default=None)
    ap.add_argument("--out", required=True, type=Path, help="Prefix: writes .seeds.csv, .csv, .md")
    a = ap.parse_args()
    df = pd.DataFrame(seed_rows(a.runs, a.designs.split(","), a.benchmarks))
    s = summary(df)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(a.out.with_suffix(".seeds.csv"), index=False, float_format="%.6g")
    s.to_csv(a.out.with_suffix(".csv"), index=False, float_format="%.6g")
    a.out.with_suffix(".md").write_text(markdown(s))
    print(markdown(s))
    print(json.dumps({"seeds": len(df)}))


if __name__ == "__main__":
    main()
