"""A preset's results: one row per seed (metrics.json and the stage manifests), one per (design, column)
with the statistics of every metric, the paper's figure for the same configuration, the degradation against
the preset's reference column and the ratio to the paper's best."""

from __future__ import annotations

import numpy as np
import pandas as pd

from flow.presets.definitions import Preset
from flow.presets.paper import paper_best
from flow.stages.folders import METRICS, stage_file
from flow.stages.manifest import read_json, read_metrics
from flow.stages.plan import Cell
from flow.tables import STAGE_NAMES, collect, summarize

# metrics whose statistics flow.tables.summarize already has (flow table's columns): congestion is its
# ace_10_mean / ace_10_std (the RUDY top-10 % ACE); the paper has no figures for them
TABLE_METRICS = ("congestion",)


def _stage_columns(folder) -> dict:
    """Per stage wall and CPU seconds, threads and 1-min load from its manifest (recorded when it ran)."""
    row = {}
    for st in STAGE_NAMES:
        man = read_json(stage_file(folder, st, "manifest")) or {}
        load = man.get("load_avg") or [np.nan]
        row.update({f"wall_{st}": man.get("seconds"), f"cpu_{st}": man.get("cpu_seconds"),
                    f"threads_{st}": man.get("threads"), f"load1_{st}": load[0]})
    return row


def placer_threads(folder) -> int | None:
    """The external placer's thread count as its stage recorded it (place, or the sample of a mixed method)."""
    for name, key in ((stage_file(folder, "place", "json").name, "placer_params"),
                      (stage_file(folder, "sample", "json").name, "method_params")):
        params = (read_json(folder / name) or {}).get(key) or {}
        if params.get("num_threads") is not None:
            return int(params["num_threads"])
    return None


def collect_cells(cells: list[Cell]) -> pd.DataFrame:
    """flow table's per-seed rows for every cell that runs, with the column, the folder, the macro
    displacement, the sample-stage seconds, the device and the stage manifests' figures."""
    frames = []
    for c in (c for c in cells if c.cfg):
        df = collect(c.cfg.out, [c.design], [c.method], c.seeds())
        extra = []
        for s in c.seeds():
            folder = c.folder(s)
            met = read_metrics(folder / METRICS)
            extra.append({"column": c.column, "folder": str(folder), "device": met.get("device"),
                          "displacement": met.get("macro_displacement_total"),
                          "sample_seconds": (met.get("stage_seconds") or {}).get("sample"),
                          "ckpt_step": (met.get("method_info") or {}).get("ckpt_step"),
                          "placer_threads": placer_threads(folder), **_stage_columns(folder)})
        frames.append(pd.concat([df.reset_index(drop=True), pd.DataFrame(extra)], axis=1))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _stats(values: pd.Series) -> dict:
    v = pd.to_numeric(values, errors="coerce").dropna()
    return {"mean": v.mean() if len(v) else np.nan, "std": v.std(ddof=1) if len(v) > 1 else np.nan,
            "best": v.min() if len(v) else np.nan}


def _metric_stats(per_seed: pd.DataFrame, metrics: tuple[str, ...]) -> pd.DataFrame:
    """Per (design, method): mean / std (ddof=1) / best of each metric, device, threads, mean stage figures."""
    rows = []
    for (d, m), g in per_seed.groupby(["design", "method"], sort=False):
        ok = g[g["status"] == "ok"]
        row = {"design": d, "method": m, "column": g["column"].iloc[0],
               "device": ",".join(sorted({str(x) for x in ok["device"].dropna()})) or "-",
               "ckpt_step": pd.to_numeric(ok["ckpt_step"], errors="coerce").max()}
        for k in (k for k in metrics if k not in TABLE_METRICS):
            row.update({f"{k}_{s}": v for s, v in _stats(ok[k]).items()})
        for st in STAGE_NAMES:
            for k in ("wall", "cpu", "load1"):
                row[f"{k}_{st}_mean"] = pd.to_numeric(ok[f"{k}_{st}"], errors="coerce").mean()
        threads = pd.to_numeric(ok[[f"threads_{st}" for st in STAGE_NAMES]].stack(), errors="coerce").dropna()
        placer = pd.to_numeric(ok["placer_threads"], errors="coerce").dropna()
        row["threads"] = _threads_text({"torch": threads, "placer": placer})
        rows.append(row)
    return pd.DataFrame(rows)


def _threads_text(counts: dict[str, pd.Series]) -> str:
    """`torch 1, placer 2`: the distinct thread counts each kind ran with."""
    parts = [f"{k} {','.join(str(int(t)) for t in sorted(set(v)))}" for k, v in counts.items() if len(v)]
    return ", ".join(parts) or "-"


def summarize_cells(preset: Preset, cells: list[Cell], per_seed: pd.DataFrame, figures: pd.DataFrame
                    ) -> pd.DataFrame:
    """One row per (design, column) run or with a paper figure: flow table's summary columns, each metric's
    statistics, the paper's (`paper_<metric>_*`), `degr_<metric>_pct` and `<metric>_to_paper_best`."""
    rows = []
    if len(per_seed):
        base = summarize(per_seed).merge(_metric_stats(per_seed, preset.metrics), on=["design", "method"])
        rows = base.to_dict("records")
    done = {(r["design"], r["column"]) for r in rows}
    has_figure = {(d, p) for d, p in zip(figures["design"], figures["paper"], strict=True)}
    for c in cells:
        v = preset.variant(c.column)
        if v.method is None and (c.design, v.paper) not in has_figure:
            continue  # a column of the paper's figures, on a design it has none for
        if (c.design, c.column) not in done:
            rows.append({"design": c.design, "method": c.method or "", "column": c.column, "n": 0,
                         "skipped": c.skip})
    ours = {c.design for c in cells}
    paper_designs = [d for d in preset.designs if d not in ours and d in set(figures["design"])]
    for d in paper_designs:  # the paper's figures on its own designs, beside columns we did not run there
        for v in preset.variants:
            if v.paper and v.column in {c.column for c in cells}:
                rows.append({"design": d, "method": "", "column": v.column, "n": 0, "skipped": "not run here"})
    df = pd.DataFrame(rows)
    if "skipped" not in df:
        df["skipped"] = ""
    df["skipped"] = df["skipped"].fillna("")
    return _with_paper(preset, df, figures)


def _with_paper(preset: Preset, df: pd.DataFrame, figures: pd.DataFrame) -> pd.DataFrame:
    paper_of = {v.column: v.paper for v in preset.variants}
    ref = preset.reference()
    for k in (k for k in preset.metrics if k not in TABLE_METRICS):
        if f"{k}_mean" not in df:
            df[f"{k}_mean"] = np.nan
            df[f"{k}_std"] = np.nan
            df[f"{k}_best"] = np.nan
        for s in ("mean", "std", "best", "degr_pct", "timeout"):
            df[f"paper_{k}_{s}"] = [_paper_value(figures, d, paper_of.get(c), k, s)
                                    for d, c in zip(df["design"], df["column"], strict=True)]
        ours_best = df.groupby("design")[f"{k}_mean"].transform("min")
        df[f"{k}_to_our_best"] = df[f"{k}_mean"] / ours_best
        best = [paper_best(figures, d, k) for d in df["design"]]
        df[f"{k}_to_paper_best"] = df[f"{k}_mean"] / best
        df[f"paper_{k}_to_paper_best"] = df[f"paper_{k}_mean"] / best
        if ref is not None:
            base = df[df["column"] == ref.column].set_index("design")[f"{k}_mean"]
            df[f"degr_{k}_pct"] = [100.0 * (m / base.get(d, np.nan) - 1.0)
                                   for d, m in zip(df["design"], df[f"{k}_mean"], strict=True)]
    return df


def _paper_value(figures: pd.DataFrame, design: str, paper: str | None, metric: str, stat: str):
    if not paper:
        return np.nan if stat != "timeout" else False
    sel = figures[(figures["design"] == design) & (figures["paper"] == paper) & (figures["metric"] == metric)]
    if not len(sel):
        return np.nan if stat != "timeout" else False
    return sel[stat].iloc[0]
