"""A preset made concrete through the grid planner (flow.stages.plan): each column's method string and
RunConfig per design (or why it does not run), and the baselines folder its `pl:` columns read."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

from flow.bookshelf.locate import benchmarks_dir
from flow.presets.definitions import Preset, Variant
from flow.stages.plan import Cell, plan_grid
from flow.stages.runner import RunConfig

MODEL_METHODS = ("macrodiff", "macrodiff-paper", "guidance-only")  # the methods `--method-option` reaches
NOT_RUN = "the paper's figures only (not run by the flow)"


@dataclass
class PresetChoice:
    """What the user chose on top of the preset's own definition."""

    columns: list[str]
    seeds: int
    method_options: dict = field(default_factory=dict)
    baselines: str | None = None
    checkpoints: Path = Path("runs/checkpoints")
    column_seeds: dict[str, int] = field(default_factory=dict)  # a column's own seed count (bench --mixed-seeds)


def default_baselines(benchmarks: str | None) -> str | None:
    """THE baselines lookup: $FLOW_BASELINES, else `baselines/` beside the benchmarks folder (--benchmarks,
    else $FLOW_BENCHMARKS; where ../shared keeps them). It holds `chipdiffusion-iccad04/<design>.macros.pl`."""
    if os.environ.get("FLOW_BASELINES"):
        return os.environ["FLOW_BASELINES"]
    root = benchmarks_dir(benchmarks)
    return str(root.parent / "baselines") if root is not None and (root.parent / "baselines").is_dir() else None


def variant_seeds(v: Variant, choice: PresetChoice) -> int:
    """The column's seed count: its own (choice.column_seeds), else the chosen count capped by the variant's."""
    if v.column in choice.column_seeds:
        return choice.column_seeds[v.column]
    return min(choice.seeds, v.seeds) if v.seeds else choice.seeds


def variant_config(v: Variant, base: RunConfig, choice: PresetChoice, method: str) -> RunConfig:
    """The run configuration of one column: its method, options, checkpoint and seed count."""
    opts = dict(v.options)
    if v.method in MODEL_METHODS:
        opts.update(choice.method_options)
    ckpt = str((choice.checkpoints / f"{v.checkpoint}.pt").resolve()) if v.checkpoint else base.ckpt
    if v.method not in MODEL_METHODS:
        ckpt = None
    return replace(base, method=method, options=opts, ckpt=ckpt, seeds=variant_seeds(v, choice))


def column_config(v: Variant, design: str, base: RunConfig, choice: PresetChoice) -> RunConfig | str:
    """The column's RunConfig on `design`, or why it does not run there (a `pl:` file that is not there)."""
    method = v.run_method(design, choice.baselines)
    if method is None:
        return NOT_RUN
    if method.startswith("pl:") and not Path(method[3:]).is_file():
        return f"no placement file {method[3:]}"
    return variant_config(v, base, choice, method)


def plan_cells(preset: Preset, designs: list[tuple[str, str]], base: RunConfig, choice: PresetChoice
               ) -> list[Cell]:
    """(design name, runner ref) x chosen columns -> the planner's cells (flow.stages.plan.missing_tasks
    then gives the seeds still to run)."""
    return plan_grid(designs, choice.columns,
                     lambda name, col: column_config(preset.variant(col), name, base, choice))
