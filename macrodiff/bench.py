"""``macrodiff bench``: one instrument for MacroDiff+ sample quality, per design.

Columns (macro-level HPWL = :func:`flow.metrics.macro_hpwl`, benchmark units; overlap = pairwise
macro overlap area in % of the core; both measured on the method's sample, before legalization):
(a) ``unguided``: the model's sample with no guidance; (b) ``macrodiff`` (default, cell-aware
guidance) and ``macrodiff-paper`` (the paper's guidance); (c) ``guidance-only``: the default
guidance alone (no model, so nothing to pull the macros toward), and ``macro-guidance-only`` the
scale-free macro-level guidance alone; (d) ``initial``: the design's own ``.pl``; (e) ``chipdiffusion``:
ChipDiffusion's published file when one is found; (f) ``mixed``: the macros of mixed-size placement.
Columns (b)-(f) are the preset MACRODIFF_BENCH (flow.presets.definitions) planned by the flow's grid planner
(flow.stages.plan): flow runs in ``<runs>/<design>/<method>/seed<k>``, a finished seed never run again, so
the final HPWL after legalization, cell placement and the legality check sits beside each sample. The
direct columns (``unguided``, ``macro-guidance-only``) are computed here, on the same seeds.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from flow.design import Design
from flow.metrics import macro_hpwl
from flow.presets.definitions import MACRODIFF_BENCH
from flow.presets.plan import PresetChoice, default_baselines, plan_cells
from flow.stages.dispatch import run_tasks
from flow.stages.folders import METRICS, stage_file
from flow.stages.manifest import read_json, read_metrics
from flow.stages.plan import Cell, design_pairs, missing_tasks
from flow.stages.runner import RunConfig, load_cached
from macrodiff.sampler import macro_overlap_pct

DIRECT_COLUMNS = ("unguided", "macro-guidance-only")  # computed here, not flow runs
# the flow columns are MACRODIFF_BENCH's (flow.presets.definitions), with their letter in the table
FLOW_COLUMNS = {"macrodiff": "b", "macrodiff-paper": "b", "guidance-only": "c", "initial": "d",
                "chipdiffusion": "e", "mixed": "f", "macrodiff-congestion": "b"}
OPTIONAL_COLUMNS = ("macrodiff-congestion",)  # run only when asked for (--columns)
DEFAULT_COLUMNS = (*DIRECT_COLUMNS, *(c for c in FLOW_COLUMNS if c not in OPTIONAL_COLUMNS))


@dataclass
class BenchConfig:
    designs: list[str]
    seeds: int = 5
    runs: Path = Path("runs/bench")
    placer: str = "builtin"
    jobs: int = 1
    mixed_seeds: int = 1
    baselines: Path | None = None  # folder holding chipdiffusion-iccad04/<design>.macros.pl (default: the flow's)
    benchmarks: str | None = None
    device: str | None = None
    ckpt: str | None = None
    columns: list[str] = field(default_factory=lambda: list(DEFAULT_COLUMNS))
    force: bool = False  # rerun the finished flow seeds too


def base_config(cfg: BenchConfig) -> RunConfig:
    """The RunConfig every flow column starts from (the preset sets method, options, checkpoint, seeds)."""
    return RunConfig(method="initial", seeds=cfg.seeds, placer=cfg.placer, out=Path(cfg.runs), plots=False,
                     benchmarks=cfg.benchmarks, device=cfg.device, ckpt=cfg.ckpt, force=cfg.force)


def plan_bench(cfg: BenchConfig) -> list[Cell]:
    """The flow columns of ``cfg.columns`` on every design: MACRODIFF_BENCH through the grid planner."""
    baselines = str(cfg.baselines) if cfg.baselines else default_baselines(cfg.benchmarks)
    choice = PresetChoice([c for c in cfg.columns if c in FLOW_COLUMNS], cfg.seeds, baselines=baselines,
                          column_seeds={"mixed": cfg.mixed_seeds})
    return plan_cells(MACRODIFF_BENCH, design_pairs(cfg.designs, cfg.benchmarks), base_config(cfg), choice)


def run_flow(cfg: BenchConfig, log=print) -> list[Cell]:
    """Run the flow columns' unfinished seeds (the planner decides which); the planned cells."""
    cells = plan_bench(cfg)
    for c in cells:
        if c.skip:
            log(f"{c.design}: column {c.column} left out ({c.skip})")
    tasks = missing_tasks(cells, cfg.force)
    total = sum(len(c.seeds()) for c in cells)
    log(f"{len(tasks)} flow seeds to run, {total - len(tasks)} finished ({cfg.jobs} jobs)")
    if tasks:
        run_tasks(tasks, jobs=cfg.jobs, progress=False)
    return cells


def unguided_rows(design: Design, cfg: BenchConfig) -> list[dict]:
    """Column (a): the model's samples without guidance."""
    from macrodiff.method import DEFAULT_CKPT
    from macrodiff.sampler import MacroDiffPipeline

    pipe = MacroDiffPipeline.from_pretrained(cfg.ckpt or DEFAULT_CKPT, cfg.device)
    return [timed_row(design, "a", "unguided", s,
                      lambda s=s: pipe.sample(design, seed=s, guidance="none", proxy="none").placement)
            for s in base_config(cfg).seed_list()]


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

    return [timed_row(design, "c", "macro-guidance-only", s, lambda s=s: sample(s))
            for s in base_config(cfg).seed_list()]


def flow_rows(design: Design, cells: list[Cell]) -> list[dict]:
    """Columns (b)-(f) of ``design`` from the planned seeds' folders (run now or before): the sample file,
    metrics.json and the sample stage's manifest; by method and seed, as the flow's outcomes are ordered."""
    mine = sorted((c for c in cells if c.cfg and c.design == design.name), key=lambda c: c.method)
    return [seed_row(design, c, s) for c in mine for s in c.seeds()]


def seed_row(design: Design, cell: Cell, seed: int) -> dict:
    """One flow row: macro-level HPWL and overlap of the sample, final HPWL, legality, sample seconds, status."""
    from flow.bookshelf import read_placement

    folder = cell.folder(seed)
    m = read_metrics(folder / METRICS)
    row = {"design": design.name, "column": FLOW_COLUMNS[cell.column], "method": cell.column, "seed": seed,
           "macro_hpwl": np.nan, "overlap_pct": np.nan, "final_hpwl": np.nan, "legal": None,
           "sample_wall_s": np.nan, "sample_cpu_s": np.nan, "status": m.get("status")}
    sample = stage_file(folder, "sample")
    if sample.exists():
        p = read_placement(sample, design)
        row["macro_hpwl"] = macro_hpwl(design, p)
        row["overlap_pct"] = macro_overlap_pct(design, p)
    if m.get("status") == "ok":
        row["final_hpwl"] = m.get("hpwl", np.nan)
    row["legal"] = m.get("legal")
    info = (read_json(stage_file(folder, "sample", "manifest")) or {}).get("info", {})
    row["sample_wall_s"] = info.get("seconds", np.nan)
    row["sample_cpu_s"] = info.get("cpu_seconds", np.nan)
    return row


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
    """Run the unfinished flow seeds and every direct column, write ``out_csv`` (summary), ``*.seeds.csv``
    and ``*.md``."""
    cells = run_flow(cfg, log)
    rows: list[dict] = []
    for d in cfg.designs:
        design = load_cached(d, cfg.benchmarks)
        if "unguided" in cfg.columns:
            rows += unguided_rows(design, cfg)
        if "macro-guidance-only" in cfg.columns:
            rows += macro_guidance_rows(design, cfg)
        rows += flow_rows(design, cells)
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
