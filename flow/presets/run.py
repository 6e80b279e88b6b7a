"""Run a preset: its checkpoints (trained or listed), the missing seeds, then a normal table folder:
table.csv (summary), table.seeds.csv, table.md, table.tex and table.json (the resolved definition)."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from flow.bookshelf.text import atomic_write_text
from flow.presets.checkpoints import CheckpointState, ensure_checkpoints, needed
from flow.presets.definitions import Preset
from flow.presets.notes import preset_notes
from flow.presets.paper import paper_figures
from flow.presets.plan import PresetChoice, plan_cells
from flow.presets.render import render_preset
from flow.presets.results import collect_cells, summarize_cells
from flow.stages.plan import Cell, run_missing
from flow.stages.runner import RunConfig, SeedOutcome


@dataclass
class Training:
    enabled: bool = False
    steps: int = 200
    data: list[Path] = field(default_factory=list)


@dataclass
class PresetResult:
    cells: list[Cell]
    per_seed: pd.DataFrame
    summary: pd.DataFrame
    ran: list[SeedOutcome]
    paths: dict[str, Path]
    checkpoints: list[CheckpointState]


def run_preset(preset: Preset, designs: list[tuple[str, str]], base: RunConfig, choice: PresetChoice,
               out_csv: Path, training: Training, *, jobs: int = 1, scheduler: str | None = None,
               progress: bool = True, echo: Callable[[str], None] = print) -> PresetResult:
    """Checkpoints, then the seeds without a finished result, then the tables (see the module docstring)."""
    specs = needed(preset, choice.columns)
    states = ensure_checkpoints(specs, choice.checkpoints, training.data, training.steps, base.device,
                                training.enabled, echo) if specs else []
    cells = plan_cells(preset, designs, base, choice)
    ran = run_missing(cells, base.force, jobs=jobs, progress=progress, scheduler=scheduler)
    per_seed = collect_cells(cells)
    figures = paper_figures(preset.paper_source)
    summary = summarize_cells(preset, cells, per_seed, figures)
    notes = preset_notes(preset, cells, figures, states, summary)
    paths = write_preset(preset, summary, per_seed, Path(out_csv), notes, definition(preset, cells, states))
    return PresetResult(cells, per_seed, summary, ran, paths, states)


def definition(preset: Preset, cells: list[Cell], states: list[CheckpointState]) -> dict:
    """What ran, resolved: per cell the method string, options, checkpoint, seeds, folder; the checkpoints."""
    runs = next((str(Path(c.cfg.out).resolve()) for c in cells if c.cfg), None)
    return {"preset": preset.name, "title": preset.title, "paper_table": preset.paper_table, "runs": runs,
            "metrics": list(preset.metrics),
            "cells": [{"design": c.design, "column": c.column, "paper": preset.variant(c.column).paper,
                       "method": c.method,
                       "options": c.cfg.options if c.cfg else None, "ckpt": c.cfg.ckpt if c.cfg else None,
                       "seeds": c.seeds(), "skipped": c.skip or None} for c in cells],
            "checkpoints": [{"name": s.spec.name, "path": str(s.path), "step": s.step, "noise": s.spec.noise,
                             "branches": s.spec.branches} for s in states]}


def write_preset(preset: Preset, summary: pd.DataFrame, per_seed: pd.DataFrame, out_csv: Path, notes: list[str],
                 resolved: dict) -> dict[str, Path]:
    """table.csv, table.seeds.csv, table.md, table.tex, table.json beside each other (all atomic)."""
    paths = {"csv": out_csv, "seeds": out_csv.with_suffix(".seeds.csv"), "md": out_csv.with_suffix(".md"),
             "tex": out_csv.with_suffix(".tex"), "json": out_csv.with_suffix(".json")}
    out_csv.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(paths["csv"], summary.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(paths["seeds"], per_seed.to_csv(index=False, float_format="%.6g"))
    atomic_write_text(paths["md"], render_preset(preset, summary, notes, "md"))
    atomic_write_text(paths["tex"], render_preset(preset, summary, notes, "tex"))
    atomic_write_text(paths["json"], json.dumps({**resolved, "notes": notes}, indent=1, default=str) + "\n")
    return paths
