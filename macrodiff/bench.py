"""``macrodiff bench``: one instrument for MacroDiff+ sample quality, per design.

Columns (macro-level HPWL = :func:`flow.metrics.macro_hpwl`, benchmark units; overlap = pairwise
macro overlap area in % of the core; both measured on the method's sample, before legalization):
(a) ``unguided``: the model's sample with no guidance; (b) ``macrodiff`` (default, cell-aware
guidance) and ``macrodiff-paper`` (the paper's guidance); (c) ``guidance-only``: the default
guidance alone (no model, so nothing to pull the macros toward), and ``macro-guidance-only`` the
scale-free macro-level guidance alone; (d) ``initial``: the design's own ``.pl``; (e) ``chipdiffusion``:
ChipDiffusion's published file when one is found; (f) ``mixed``: the macros of mixed-size placement.
Every column except (a) is a flow run (``runs/<design>/<method>/seed<k>``, resumable), so the final
HPWL after legalization, cell placement and the legality check sits beside it.
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from flow.design import Design
from flow.metrics import macro_hpwl
from flow.stages.folders import stage_file
from macrodiff.sampler import macro_overlap_pct

CHIPDIFFUSION_DIR = "baselines/chipdiffusion-iccad04"
DIRECT_COLUMNS = ("unguided", "macro-guidance-only")  # computed here, not flow runs
FLOW_COLUMNS = {"macrodiff": "b", "macrodiff-paper": "b", "guidance-only": "c", "initial": "d",
                "chipdiffusion": "e", "mixed": "f"}


@dataclass
class BenchConfig:
    designs: list[str]
    seeds: int = 5
    runs: Path = Path("runs/bench")
    placer: str = "builtin"
    jobs: int = 1
    mixed_seeds: int = 1
    baselines: Path | None = None  # folder with <design>.macros.pl (ChipDiffusion's)
    benchmarks: str | None = None
    device: str | None = None
    ckpt: str | None = None
    columns: list[str] = field(default_factory=lambda: [*DIRECT_COLUMNS, *FLOW_COLUMNS])


def chipdiffusion_file(design: str, cfg: BenchConfig) -> Path | None:
    root = cfg.baselines
    if root is None and cfg.benchmarks:
        root = Path(cfg.benchmarks).parent / CHIPDIFFUSION_DIR
    if root is None and os.environ.get("FLOW_BENCHMARKS"):
        root = Path(os.environ["FLOW_BENCHMARKS"]).parent / CHIPDIFFUSION_DIR
    f = None if root is None else Path(root) / f"{Path(design).stem}.macros.pl"
    return f if f is not None and f.exists() else None


def flow_method(column: str, design: str, cfg: BenchConfig) -> str | None:
    if column == "chipdiffusion":
        f = chipdiffusion_file(design, cfg)
        return None if f is None else f"pl:{f}"
    return "dreamplace-mixed" if column == "mixed" else column


def run_flow(cfg: BenchConfig, log=print) -> list:
    """The flow runs of every column (finished seeds are skipped by the flow's own resume)."""
    from flow.stages.dispatch import run_tasks
    from flow.stages.runner import RunConfig, resolve

    tasks = []
    for d in cfg.designs:
        for col in cfg.columns:
            if col not in FLOW_COLUMNS:
                continue
            m = flow_method(col, d, cfg)
            if m is None:
                log(f"{d}: no ChipDiffusion file found, column (e) left out")
                continue
            n = cfg.mixed_seeds if col == "mixed" else cfg.seeds
            rc = resolve(RunConfig(method=m, seeds=n, placer=cfg.placer, out=Path(cfg.runs), plots=False,
                                   benchmarks=cfg.benchmarks, device=cfg.device, ckpt=cfg.ckpt))
            tasks += [(d, rc, s) for s in rc.seed_list()]
    log(f"{len(tasks)} flow seeds ({cfg.jobs} jobs)")
    return run_tasks(tasks, jobs=cfg.jobs, progress=False)


def unguided_rows(design: Design, cfg: BenchConfig) -> list[dict]:
    """Column (a): the model's samples without guidance."""
    from macrodiff.method import DEFAULT_CKPT
    from macrodiff.sampler import MacroDiffPipeline

    pipe = MacroDiffPipeline.from_pretrained(cfg.ckpt or DEFAULT_CKPT, cfg.device)
    return [timed_row(design, "a", "unguided", s,
                      lambda s=s: pipe.sample(design, seed=s, guidance="none", proxy="none").placement)
            for s in range(cfg.seeds)]


def timed_row(design: Design, column: str, method: str, seed: int, sample) -> dict:
    """One direct (non-flow) row: ``sample()`` timed, its macro-level HPWL and overlap."""
    t, c = time.perf_counter(), time.process_time()
    placed = sample()
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    return {"design": design.name, "column": column, "method": method, "seed": seed,
            "macro_hpwl": macro_hpwl(design, placed), "overlap_pct": macro_overlap_pct(design, placed),
            "final_hpwl": np.nan, "legal": None, "sample_wall_s": wall, "sample_cpu_s": cpu}


def macro_guidance_rows(design: Design, cfg: BenchConfig) -> list[dict]:
    """Column (c'): the scale-free macro-level guidance (``macro``) alone from random centres."""
    from macrodiff.graph import build_graph, placement_from_positions
    from macrodiff.guidance import make_guidance
    from macrodiff.sampler import guide_from_random

    def sample(seed: int):
        g = build_graph(design)
        gen = torch.Generator().manual_seed(seed)
        out = guide_from_random(g, make_guidance(design, g, "macro"), generator=gen, record_path=False)
        return placement_from_positions(design, g, out.positions)

    return [timed_row(design, "c", "macro-guidance-only", s, lambda s=s: sample(s)) for s in range(cfg.seeds)]


def flow_rows(design: Design, outcomes: list) -> list[dict]:
    """Columns (b)-(f) from the flow's seed folders: the sample file and metrics.json."""
    from flow.bookshelf import read_placement

    rows = []
    for r in outcomes:
        if r.design != design.name and Path(r.design).stem != design.name:
            continue
        col = "chipdiffusion" if r.method.startswith("pl:") else ("mixed" if r.method == "dreamplace-mixed"
                                                                     else r.method)
        row = {"design": design.name, "column": FLOW_COLUMNS.get(col, "?"), "method": col, "seed": r.seed,
               "macro_hpwl": np.nan, "overlap_pct": np.nan, "final_hpwl": np.nan, "legal": None,
               "sample_wall_s": np.nan, "sample_cpu_s": np.nan, "status": r.status}
        sample = stage_file(r.folder, "sample")
        if sample.exists():
            p = read_placement(sample, design)
            row["macro_hpwl"] = macro_hpwl(design, p)
            row["overlap_pct"] = macro_overlap_pct(design, p)
        metrics = stage_file(r.folder, "evaluate")
        if metrics.exists():
            m = json.loads(metrics.read_text())
            row["final_hpwl"] = m.get("hpwl", np.nan) if m.get("status", "ok") == "ok" else np.nan
            row["legal"] = m.get("legal")
        man = stage_file(r.folder, "sample", "manifest")
        if man.exists():
            info = json.loads(man.read_text()).get("info", {})
            row["sample_wall_s"] = info.get("seconds", np.nan)
            row["sample_cpu_s"] = info.get("cpu_seconds", np.nan)
        rows.append(row)
    return rows


def summarize(rows: list[dict]) -> pd.DataFrame:
    """Per design and column: mean / std (ddof=1) of macro HPWL, overlap, final HPWL; seconds; n."""
    df = pd.DataFrame(rows)
    g = df.groupby(["design", "column", "method"], sort=True)
    out = g.agg(n=("seed", "count"), macro_hpwl=("macro_hpwl", "mean"), macro_hpwl_std=("macro_hpwl", "std"),
                overlap_pct=("overlap_pct", "mean"), final_hpwl=("final_hpwl", "mean"),
                final_hpwl_std=("final_hpwl", "std"), final_best=("final_hpwl", "min"),
                sample_wall_s=("sample_wall_s", "mean"), sample_cpu_s=("sample_cpu_s", "mean")).reset_index()
    ref = out[out.method == "initial"].set_index("design")["macro_hpwl"]
    out["macro_vs_initial"] = out.macro_hpwl / out.design.map(ref)
    fref = out[out.method == "initial"].set_index("design")["final_hpwl"]
    out["final_vs_initial"] = out.final_hpwl / out.design.map(fref)
    return out


def markdown(summary: pd.DataFrame) -> str:
    cols = ["design", "column", "method", "n", "macro_hpwl", "macro_vs_initial", "overlap_pct", "final_hpwl",
            "final_vs_initial", "sample_wall_s", "sample_cpu_s"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in summary[cols].iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, float):
                v = "" if np.isnan(v) else (f"{v:.4g}" if abs(v) < 1e3 else f"{v:.5g}")
            cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(rows: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def run_bench(cfg: BenchConfig, out_csv: Path, log=print) -> pd.DataFrame:
    """Run (or resume) every column and write ``out_csv`` (summary), ``*.seeds.csv`` and ``*.md``."""
    from flow.stages.runner import load_cached

    outcomes = run_flow(cfg, log)
    rows: list[dict] = []
    for d in cfg.designs:
        design = load_cached(d, cfg.benchmarks)
        if "unguided" in cfg.columns:
            rows += unguided_rows(design, cfg)
        if "macro-guidance-only" in cfg.columns:
            rows += macro_guidance_rows(design, cfg)
        rows += flow_rows(design, outcomes)
    out_csv = Path(out_csv)
    write_csv(rows, out_csv.with_suffix(".seeds.csv"))
    summary = summarize(rows)
    tmp = out_csv.with_name(f".{out_csv.name}.tmp")
    summary.to_csv(tmp, index=False)
    tmp.replace(out_csv)
    md = markdown(summary)
    out_csv.with_suffix(".md").write_text(md + "\n")
    log(md)
    return summary
