"""Comparison tables: run what is missing, collect `metrics.json`, summarize, render CSV / Markdown / LaTeX.

Statistics are over the successful seeds; `std` is the SAMPLE standard deviation (ddof=1), stated in
the CSV (`std_ddof` column) and in the Markdown / LaTeX notes. The paper's Table 1 (x1e6, ISPD2005)
ships as `flow/data/paper_table1_hpwl.csv` and is shown beside ours for the designs it covers.
"""

from __future__ import annotations

import math
from importlib import resources
from io import StringIO
from pathlib import Path

import numpy as np
import pandas as pd

from flow.bookshelf.text import atomic_write_text
from flow.stages import plan
from flow.stages.folders import METRICS as METRICS_JSON
from flow.stages.folders import STAGE_OUTPUTS
from flow.stages.manifest import read_metrics
from flow.stages.plan import design_pairs, method_grid
from flow.stages.runner import RunConfig, SeedOutcome, seed_dir

STAGE_NAMES = tuple(STAGE_OUTPUTS)  # sample, legalize, place, finalize, evaluate
SUMMARY_COLUMNS = ["design", "method", "n", "mean", "std", "std_ddof", "best", "worst", "median", "failures",
                   "missing", "placer", "legal_all", "repaired", "ratio_to_best"]
REPAIRED_MARK = "†"  # a cell whose seeds include one repaired in finalize
EXPONENT = 6


def paper_table() -> pd.DataFrame:
    """The paper's Table 1 (design, method, mean, std, best; x1e6; T/O -> NaN with `timeout` True)."""
    text = resources.files("flow").joinpath("data", "paper_table1_hpwl.csv").read_text()
    df = pd.read_csv(StringIO(text), dtype=str)
    df["timeout"] = df["mean"].str.strip().eq("T/O")
    for c in ("mean", "std", "best"):
        df[c] = pd.to_numeric(df[c], errors="coerce")
    return df


def run_missing(designs: list[str], methods: list[str], cfg: RunConfig, jobs: int = 1,
                progress: bool = True, scheduler: str | None = None) -> list[SeedOutcome]:
    """Run every (design, method, seed) the grid planner finds unfinished (all of them with --force); on
    Dask with jobs > 1 or a scheduler (flow.stages.grid)."""
    cells = method_grid(design_pairs(designs, cfg.benchmarks), methods, cfg)
    return plan.run_missing(cells, cfg.force, jobs=jobs, progress=progress, scheduler=scheduler)


def collect(runs: Path, designs: list[str], methods: list[str], seeds: list[int]) -> pd.DataFrame:
    """One row per (design, method, seed) from metrics.json (status `missing` where there is none)."""
    rows = []
    for d in designs:
        for m in methods:
            for s in seeds:
                folder = seed_dir(runs, d, m, s)
                met = read_metrics(folder / METRICS_JSON)
                row = {"design": d, "method": m, "seed": s, "status": met.get("status"), "hpwl": met.get("hpwl"),
                       "hpwl_weighted": met.get("hpwl_weighted"), "macro_hpwl": met.get("macro_hpwl"),
                       "legal": met.get("legal"), "placer": met.get("placer"), "reason": met.get("reason", ""),
                       "total_seconds": met.get("total_seconds"), **_repair_row(met), **_congestion_row(met)}
                for st in STAGE_NAMES:
                    row[f"time_{st}"] = (met.get("stage_seconds") or {}).get(st)
                rows.append(row)
    return pd.DataFrame(rows)


def _congestion_row(met: dict) -> dict:
    """The seed's headline routability figures (top-10 % ACE and peak RUDY congestion), NaN when absent."""
    c = met.get("congestion") or {}
    return {"ace_10": c.get("ace_10", np.nan), "congestion_peak": c.get("peak", np.nan)}


def _repair_row(met: dict) -> dict:
    """The finalize repair of one seed: whether, how many cells moved, total and max displacement."""
    rep = met.get("repair") or {}
    return {"repaired": bool(met.get("repaired_in_finalize")), "repair_cells_moved": rep.get("cells_moved"),
            "repair_displacement_total": rep.get("displacement_total"),
            "repair_displacement_max": rep.get("displacement_max")}


def _repair_summary(ok: pd.DataFrame) -> dict:
    """Seeds repaired in finalize, cells those repairs moved (summed) and the largest displacement."""
    if "repaired" not in ok:
        return {"repaired": 0, "repair_cells_moved": 0, "repair_displacement_max": np.nan}
    rep = ok[ok["repaired"].eq(True)]
    return {"repaired": len(rep),
            "repair_cells_moved": int(pd.to_numeric(rep["repair_cells_moved"], errors="coerce").fillna(0).sum()),
            "repair_displacement_max": pd.to_numeric(rep["repair_displacement_max"], errors="coerce").max()}


def summarize(per_seed: pd.DataFrame) -> pd.DataFrame:
    """design method n mean std (ddof=1) best worst median failures placer + mean stage times + ratio."""
    out = []
    for (d, m), g in per_seed.groupby(["design", "method"], sort=False):
        ok = g[(g["status"] == "ok") & g["hpwl"].notna()]
        h = ok["hpwl"].astype(float)
        row = {"design": d, "method": m, "n": len(h), "mean": h.mean() if len(h) else np.nan,
               "std": h.std(ddof=1) if len(h) > 1 else np.nan, "std_ddof": 1,
               "best": h.min() if len(h) else np.nan, "worst": h.max() if len(h) else np.nan,
               "median": h.median() if len(h) else np.nan, "failures": int((g["status"] == "failed").sum()),
               "missing": int((g["status"] == "missing").sum()),
               "corrupt": int((g["status"] == "corrupt").sum()),
               "placer": ",".join(sorted({str(p) for p in ok["placer"].dropna()})) or "-",
               "legal_all": bool(len(ok) and ok["legal"].eq(True).all()),
               **_repair_summary(ok)}
        for st in STAGE_NAMES:
            row[f"time_{st}_mean"] = pd.to_numeric(ok[f"time_{st}"], errors="coerce").mean()
        row["total_seconds_mean"] = pd.to_numeric(ok["total_seconds"], errors="coerce").mean()
        for key in ("ace_10", "congestion_peak"):
            v = pd.to_numeric(ok[key], errors="coerce").dropna() if key in ok else pd.Series(dtype=float)
            row[f"{key}_mean"] = v.mean() if len(v) else np.nan
            row[f"{key}_std"] = v.std(ddof=1) if len(v) > 1 else np.nan
        out.append(row)
    df = pd.DataFrame(out)
    if df.empty:
        return pd.DataFrame(columns=SUMMARY_COLUMNS)
    df["ratio_to_best"] = df["mean"] / df.groupby("design")["mean"].transform("min")
    rest = [c for c in df.columns if c not in SUMMARY_COLUMNS]
    return df[SUMMARY_COLUMNS + rest]


# ----- rendering ---------------------------------------------------------------------------------------
def _num(v, scale: float, digits: int = 2) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v / scale:.{digits}f}"


def _cell(mean, std, best, scale: float, pm: str) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "-"
    text = _num(mean, scale)
    if not (std is None or (isinstance(std, float) and math.isnan(std))):
        text += f" {pm} {_num(std, scale)}"
    if not (best is None or (isinstance(best, float) and math.isnan(best))):
        text += f" ({_num(best, scale)})"
    return text


def table_exponent(summary: pd.DataFrame, with_paper: bool) -> int:
    """Unit of the HPWL columns: 1e6 as in the paper's Table 1 (always when the paper's figures are
    shown), 1e3 or 1 for small designs whose HPWL would otherwise print as 0.09."""
    means = pd.to_numeric(summary["mean"], errors="coerce").dropna()
    smallest = float(means.min()) if len(means) else 10.0**EXPONENT
    if with_paper or smallest >= 10.0**EXPONENT:
        return EXPONENT
    return 3 if smallest >= 1e3 else 0


def _context(summary: pd.DataFrame, latex: bool) -> dict:
    pm = r"$\pm$" if latex else "±"
    mark = r"$^\dagger$" if latex else f" {REPAIRED_MARK}"
    esc = (lambda s: str(s).replace("_", r"\_").replace("%", r"\%").replace("&", r"\&")) if latex else str
    designs = list(dict.fromkeys(summary["design"]))
    methods = list(dict.fromkeys(summary["method"]))
    paper = paper_table()
    paper = paper[paper["design"].isin(designs)]
    paper_methods = list(dict.fromkeys(paper["method"]))
    exponent = table_exponent(summary, with_paper=len(paper) > 0)
    scale = 10.0**exponent
    columns = [esc(m) for m in methods] + [f"{esc(m)} (paper)" for m in paper_methods]
    rows, ratio_rows = [], []
    for d in designs:
        s = summary[summary["design"] == d].set_index("method")
        p = paper[paper["design"] == d].set_index("method")
        cells = [_cell(*(s.loc[m, k] if m in s.index else np.nan for k in ("mean", "std", "best")), scale, pm)
                 + (mark if m in s.index and s.loc[m, "repaired"] else "") for m in methods]
        ratios = [_num(s.loc[m, "ratio_to_best"], 1.0, 3) if m in s.index else "-" for m in methods]
        pbest = p["mean"].min() if len(p) else np.nan
        for m in paper_methods:
            if m not in p.index:
                cells.append("-")
                ratios.append("-")
            elif p.loc[m, "timeout"]:
                cells.append("T/O")
                ratios.append("-")
            else:
                cells.append(_cell(p.loc[m, "mean"] * scale, p.loc[m, "std"] * scale, p.loc[m, "best"] * scale,
                                   scale, pm))
                ratios.append(_num(p.loc[m, "mean"] / pbest, 1.0, 3))
        rows.append({"design": esc(d), "cells": cells})
        ratio_rows.append({"design": esc(d), "cells": ratios})
    time_cols = [f"{st} s" for st in STAGE_NAMES]
    detail = [{"design": esc(r.design), "method": esc(r.method), "n": r.n, "failures": r.failures,
               "repaired": r.repaired,
               "mean": _num(r.mean, scale, 3), "std": _num(r.std, scale, 3), "best": _num(r.best, scale, 3),
               "worst": _num(r.worst, scale, 3), "median": _num(r.median, scale, 3), "placer": r.placer,
               "times": [_num(getattr(r, f"time_{st}_mean"), 1.0, 2) for st in STAGE_NAMES],
               "ace_10": congestion_cell(getattr(r, "ace_10_mean", None), getattr(r, "ace_10_std", None))}
              for r in summary.itertuples()]
    placers = ", ".join(sorted({p for p in summary["placer"] if p and p != "-"})) or "-"
    return {"title": "HPWL comparison (shaped like the MacroDiff+ paper's Table 1)", "exponent": exponent,
            "columns": columns, "rows": rows, "ratio_rows": ratio_rows, "paper_methods": paper_methods,
            "detail": detail, "time_cols": time_cols, "placers": esc(placers),
            "repaired": [f"{esc(r.design)} {esc(r.method)}: {r.repaired} of {r.n} seeds, {r.repair_cells_moved} "
                         f"cells moved, max displacement {_num(r.repair_displacement_max, 1.0, 0)}"
                         for r in summary.itertuples() if r.repaired],
            "caption": f"HPWL ($\\times 10^{exponent}$): mean $\\pm$ sample std (ddof=1) (best)"}


def table_context(summary: pd.DataFrame) -> dict:
    """The Markdown table's columns and cells (the paper's figures beside), for other renderers (`flow report`)."""
    return _context(summary, latex=False)


METRICS = ("hpwl", "congestion")


def congestion_cell(mean: float | None, std: float | None) -> str:
    """One congestion cell as every table prints it: the top-10 % ACE (summarize's ace_10_mean / ace_10_std) mean
    ± std, four decimals; `-` for none."""
    if mean is None or pd.isna(mean):
        return "-"
    return f"{mean:.4f}" + ("" if std is None or pd.isna(std) else f" ± {std:.4f}")


def render_markdown(summary: pd.DataFrame, notes: list[str] | None = None, metrics: tuple[str, ...] = ("hpwl",)
                    ) -> str:
    from flow.stages.render import render

    text = render("table.md.j2", **_context(summary, latex=False), notes=list(notes or []))
    return text + (congestion_markdown(summary) if "congestion" in metrics else "")


def congestion_markdown(summary: pd.DataFrame) -> str:
    """Top-10 % ACE (RUDY, flow.metrics.congestion) per design and method: mean ± std over the seeds."""
    designs = list(dict.fromkeys(summary["design"]))
    methods = list(dict.fromkeys(summary["method"]))
    lines = ["", "## Congestion: top-10 % ACE (RUDY; mean ± std over the seeds; 1.0 = at routing capacity)", "",
             "| Design | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for d in designs:
        s = summary[summary["design"] == d].set_index("method")
        cells = []
        for m in methods:
            mean = s.loc[m, "ace_10_mean"] if m in s.index and "ace_10_mean" in s else np.nan
            std = s.loc[m, "ace_10_std"] if m in s.index and "ace_10_std" in s else np.nan
            cells.append(congestion_cell(mean, std))
        lines.append(f"| {d} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def render_latex(summary: pd.DataFrame) -> str:
    from flow.stages.render import render

    return render("table.tex.j2", **_context(summary, latex=True))


def write_tables(summary: pd.DataFrame, per_seed: pd.DataFrame, out_csv: Path,
                 notes: list[str] | None = None, metrics: tuple[str, ...] = ("hpwl",)) -> dict[str, Path]:
    """table.csv (summary), table.seeds.csv (per seed), table.md (with `notes`), table.tex; all atomic."""
    out_csv = Path(out_csv)
    paths = {"csv": out_csv, "seeds": out_csv.with_suffix(".seeds.csv"), "md": out_csv.with_suffix(".md"),
             "tex": out_csv.with_suffix(".tex")}
    atomic_write_text(paths["csv"], summary.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(paths["seeds"], per_seed.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(paths["md"], render_markdown(summary, notes, metrics))
    atomic_write_text(paths["tex"], render_latex(summary))
    return paths


def build_table(designs: list[str], methods: list[str], cfg: RunConfig, out_csv: Path, jobs: int = 1,
                scheduler: str | None = None, *,
                progress: bool = True, notes: list[str] | None = None, metrics: tuple[str, ...] = ("hpwl",),
                ) -> tuple[pd.DataFrame, pd.DataFrame, list[SeedOutcome], dict[str, Path]]:
    """Run what is missing, collect everything, write the tables (`notes` go into table.md)."""
    ran = run_missing(designs, methods, cfg, jobs=jobs, progress=progress, scheduler=scheduler)
    names = [name for name, _ in design_pairs(designs, cfg.benchmarks)]
    summary, per_seed, paths = table_of_runs(cfg.out, names, methods, cfg.seed_list(), out_csv, notes, metrics)
    return summary, per_seed, ran, paths


def table_of_runs(runs: Path, designs: list[str], methods: list[str], seeds: list[int], out_csv: Path,
                  notes: list[str] | None = None, metrics: tuple[str, ...] = ("hpwl",)
                  ) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, Path]]:
    """Collect the finished seeds under ``runs`` (design names, method folder names) and write the tables."""
    per_seed = collect(runs, designs, methods, seeds)
    summary = summarize(per_seed)
    return summary, per_seed, write_tables(summary, per_seed, out_csv, notes, metrics)
