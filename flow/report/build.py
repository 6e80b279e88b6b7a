"""`flow report`: the context the HTML template reads, and the report written atomically."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from flow.errors import FlowError
from flow.report.designs import FoundDesign, find_design
from flow.report.images import Images
from flow.report.pictures import final_cards, gif_cards, stage_block
from flow.report.provenance import failures, input_hashes, versions
from flow.report.seeds import SeedView, read_seed
from flow.report.source import Source, find_source


@dataclass
class Report:
    path: Path
    images: int
    image_bytes: int
    seeds: int
    notes: list[str]


def _table(source: Source) -> tuple[pd.DataFrame, dict]:
    """The summary and the table.md context (ours, then the paper's figures beside where it has them)."""
    from flow.tables import collect, summarize, table_context

    groups: dict[tuple[str, str], list[int]] = {}
    for d, m, s in source.rows:
        groups.setdefault((d, m), []).append(s)
    per_seed = pd.concat([collect(source.runs, [d], [m], seeds) for (d, m), seeds in groups.items()],
                         ignore_index=True)
    summary = summarize(per_seed)
    return summary, table_context(summary)


def _notes(found: dict[str, FoundDesign], methods: list[str]) -> list[str]:
    """The lines table.md carries (`initial` is an oracle on a `generate --like` design), and designs not found."""
    from flow.generate.marker import oracle_note

    notes = [f"`initial` on {n}" for f in found.values() if "initial" in methods and f.aux
             and (n := oracle_note(f.aux.parent, f.aux.stem))]
    return notes + [f"{f.name}: {f.note}; stage HPWLs before the final one and pictures the runs did not draw "
                    "are left out" for f in found.values() if f.design is None]


def _designs(seeds: list[SeedView], found: dict[str, FoundDesign]) -> list[dict]:
    out = []
    for name, f in found.items():
        ev = next((s.metrics["evaluation"] for s in seeds if s.design == name and s.metrics.get("evaluation")), {})
        out.append({"name": name, "cells": ev.get("num_cells"), "macros": ev.get("num_macros"),
                    "movable_macros": ev.get("num_movable_macros"), "pads": ev.get("num_pads"),
                    "nets": ev.get("num_nets"), "found": f.note})
    return out


def _header(source: Source, seeds: list[SeedView], summary: pd.DataFrame, methods: list[str]) -> dict:
    from flow.methods.registry import list_methods

    desc = dict(list_methods())
    status = pd.Series([s.status for s in seeds]).value_counts().to_dict()
    finished = sorted(t for s in seeds if (t := _finished(s)))
    best = []
    for d, g in summary.groupby("design", sort=False):
        g = g[g["mean"].notna()]
        if len(g):
            r = g.loc[g["mean"].idxmin()]
            best.append({"design": d, "method": r["method"], "mean": r["mean"], "n": int(r["n"])})
    return {"given": str(source.given), "runs": str(source.runs), "table": str(source.table or ""),
            "design_names": list(dict.fromkeys(s.design for s in seeds)),
            "seeds": len(seeds), "ok": status.get("ok", 0), "failed": status.get("failed", 0),
            "missing": status.get("missing", 0), "seed_list": sorted({s.seed for s in seeds}),
            "methods": [{"name": m, "desc": desc.get(m) or desc.get(m.split(":")[0] + ":PATH", "")} for m in methods],
            "placers": sorted({str(s.metrics["placer"]) for s in seeds if s.metrics.get("placer")}),
            "devices": sorted({str(s.metrics["device"]) for s in seeds if s.metrics.get("device")}),
            "compute_s": sum(float(s.metrics.get("total_seconds") or 0) for s in seeds),
            "first": finished[0] if finished else "", "last": finished[-1] if finished else "", "best": best,
            "made": time.strftime("%Y-%m-%d %H:%M")}


def _finished(seed: SeedView) -> str | None:
    from flow.stages.folders import stage_file
    from flow.stages.manifest import read_json

    m = read_json(stage_file(seed.folder, "evaluate", "manifest")) if seed.status == "ok" else None
    return (m or {}).get("finished", "").replace("T", " ") or None


def _preset(source: Source) -> dict | None:
    """A preset's own table (its `.md`, with the paper's ablation / runtime figures beside), or None."""
    meta = source.preset
    md = source.table.with_suffix(".md") if source.table else None
    if not meta or md is None or not md.is_file():
        return None
    return {"name": meta["preset"], "title": meta.get("title") or meta["preset"], "markdown": md.read_text()}


def build_context(source: Source, images: Images, hints: list[Path], benchmarks: str | None = None) -> dict:
    from flow.stages.runner import seed_dir

    seeds = [read_seed(seed_dir(source.runs, d, m, s), d, m, s) for d, m, s in source.rows]
    design_names = list(dict.fromkeys(s.design for s in seeds))
    methods = list(dict.fromkeys(s.method for s in seeds))
    found = {d: find_design(d, [s for s in seeds if s.design == d], source.runs, hints, benchmarks)
             for d in design_names}
    groups = {(d, m): [s for s in seeds if s.design == d and s.method == m] for d in design_names for m in methods}
    groups = {k: v for k, v in groups.items() if v}
    summary, table = _table(source)
    finals = [{"design": d, "cards": final_cards({m: v for (dd, m), v in groups.items() if dd == d}, found[d], images)}
              for d in design_names]
    stages = [stage_block(m, [s for s in seeds if s.method == m], found, images) for m in methods]
    return {"header": _header(source, seeds, summary, methods), "designs": _designs(seeds, found), "table": table,
            "preset": _preset(source),
            "notes": _notes(found, methods), "finals": finals, "stages": stages, "gifs": gif_cards(groups, images),
            "failures": failures(seeds), "versions": versions(seeds), "hashes": input_hashes(seeds)}


def build_report(given: Path, out: Path, *, runs: Path | None = None, hints: list[Path] | None = None,
                 images_beside: bool = False, benchmarks: str | None = None) -> Report:
    """Render the report of `given` (runs folder or table) to `out` (one file, or with `<stem>_files/`)."""
    from flow.bookshelf.text import atomic_write_text
    from flow.stages.render import render_html

    source = find_source(Path(given), Path(runs) if runs else None)
    if not source.rows:
        raise FlowError(f"{given}: no seed folder to report (runs folder {source.runs})")
    out = Path(out)
    images = Images(out.parent / f"{out.stem}_files" if images_beside else None)
    ctx = build_context(source, images, [Path(h) for h in hints or []], benchmarks)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, render_html("report.html.j2", **ctx, embedded=not images_beside))
    return Report(out, images.count, images.bytes, len(source.rows), ctx["notes"])
