"""The lines a preset's table carries: where the paper's figures come from, what each column ran, what did not
run and why, the checkpoints' training, and (runtime) the hardware the paper's seconds are for."""

from __future__ import annotations

import pandas as pd

from flow.presets.checkpoints import CheckpointState
from flow.presets.definitions import Preset
from flow.presets.paper import SOURCES
from flow.presets.plan import NOT_RUN
from flow.stages.plan import Cell
from flow.tables import REPAIRED_MARK


def _designs(preset: Preset, cells: list[Cell], figures: pd.DataFrame) -> list[str]:
    ours = list(dict.fromkeys(c.design for c in cells))
    paper = set(figures["design"])
    lines = [f"Designs run here: {', '.join(ours)}; the paper's: {', '.join(preset.designs)}."]
    alien = [d for d in ours if d not in paper]
    if alien:
        lines.append(f"The paper has no figures for {', '.join(alien)}: its figures appear on its own designs "
                     "(rows where ours reads *not run*), and the ratio to the paper's best needs one of them.")
    return lines


def _columns(preset: Preset, cells: list[Cell]) -> list[str]:
    lines = []
    for col in dict.fromkeys(c.column for c in cells):
        ran = [c for c in cells if c.column == col and c.cfg]
        v = preset.variant(col)
        if ran:
            c = ran[0]
            opts = ", ".join(f"{k}={val}" for k, val in sorted(c.cfg.options.items()))
            what = f"`{v.method if v.method and '{' in v.method else c.method}`" + (f" ({opts})" if opts else "")
            what += f", {c.cfg.seeds} seed{'s' if c.cfg.seeds != 1 else ''}"
        else:
            what = "not run"
        paper = f"; the paper's *{v.paper}*" if v.paper else "; not in the paper"
        lines.append(f"{col}: {what}{paper}. {v.note}".rstrip())
    return lines


def _skips(cells: list[Cell]) -> list[str]:
    return [f"{c.design} / {c.column} not run: {c.skip}." for c in cells if c.skip and c.skip != NOT_RUN]


def _checkpoints(states: list[CheckpointState]) -> list[str]:
    if not states:
        return []
    steps = {s.step for s in states}
    lines = [f"Checkpoints: {', '.join(f'{s.path.name} (step {s.step})' for s in states)}, each trained by "
             "`macrodiff train --noise N --branches B` on the same data (table.json lists them); the paper "
             "trained on 8,000 rewired ISPD2005 netlists."]
    if len(steps) > 1:
        lines.append("The checkpoints were trained for different numbers of steps: the columns are not like for "
                     "like (re-run with --train --train-steps N to bring them level).")
    return lines


def _failures(summary: pd.DataFrame) -> list[str]:
    if "failures" not in summary:
        return []
    bad = summary[pd.to_numeric(summary["failures"], errors="coerce").fillna(0) > 0]
    return [f"{r.design} / {r.column}: {int(r.failures)} seed(s) failed (table.seeds.csv has the reasons)."
            for r in bad.itertuples()]


def _repaired(summary: pd.DataFrame) -> list[str]:
    if "repaired" not in summary:
        return []
    rep = summary[pd.to_numeric(summary["repaired"], errors="coerce").fillna(0) > 0]
    return [f"{REPAIRED_MARK} {r.design} / {r.column}: {int(r.repaired)} of {int(r.n)} seeds illegal as the placer "
            f"returned them, repaired in finalize ({int(r.repair_cells_moved)} cells moved; metrics.json `repair`)."
            for r in rep.itertuples()]


def _runtime(preset: Preset, summary: pd.DataFrame) -> list[str]:
    if preset.paper_source != "runtime":
        return []
    devices = sorted({d for d in summary.get("device", pd.Series(dtype=str)).dropna() if d and d != "-"})
    return [f"The paper's seconds are for an NVIDIA RTX A6000 GPU (with an AMD EPYC 7513 CPU); ours ran on "
            f"{', '.join(devices) or '-'} (the per-stage table gives the threads and the load). The sample stage "
            "is the macro placement generation the paper timed."]


def _congestion(preset: Preset) -> list[str]:
    if "congestion" not in preset.metrics:
        return []
    return ["Top-10 % ACE (RUDY): the mean congestion of the 10 % most congested g-cells (flow.metrics.congestion; "
            "1.0 = at routing capacity), mean ± std over the seeds as `flow table --metrics hpwl,congestion` has it; "
            "the paper reports no congestion."]


def preset_notes(preset: Preset, cells: list[Cell], figures: pd.DataFrame, states: list[CheckpointState],
                 summary: pd.DataFrame) -> list[str]:
    head = [f"The paper's figures: {SOURCES[preset.paper_source]}. The preset: {preset.description}."]
    return (head + _designs(preset, cells, figures) + _columns(preset, cells) + _skips(cells) + _checkpoints(states)
            + _runtime(preset, summary) + _congestion(preset) + _repaired(summary) + _failures(summary))
