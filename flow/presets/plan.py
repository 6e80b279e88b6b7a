"""A preset made concrete: one `Cell` per (design, column), the method string and RunConfig it runs with
(or why it does not run), and the seed tasks that have no finished result yet."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

from flow.bookshelf.locate import benchmarks_dir
from flow.presets.definitions import Preset, Variant
from flow.stages.runner import RunConfig, resolve, seed_dir

MODEL_METHODS = ("macrodiff", "macrodiff-paper", "guidance-only")  # the methods `--method-option` reaches


@dataclass
class PresetChoice:
    """What the user chose on top of the preset's own definition."""

    columns: list[str]
    seeds: int
    method_options: dict = field(default_factory=dict)
    baselines: str | None = None
    checkpoints: Path = Path("runs/checkpoints")


@dataclass
class Cell:
    design: str  # the design's name (its .aux stem)
    ref: str  # what the runner loads (a name or an .aux path)
    variant: Variant
    method: str | None = None  # None: not run (see skip)
    cfg: RunConfig | None = None
    skip: str = ""

    def seeds(self) -> list[int]:
        return self.cfg.seed_list() if self.cfg else []

    def folder(self, seed: int) -> Path:
        return seed_dir(self.cfg.out, self.design, self.method, seed)


def default_baselines(benchmarks: str | None) -> str | None:
    """$FLOW_BASELINES, else `baselines/` beside the benchmarks folder (where ../shared keeps them)."""
    if os.environ.get("FLOW_BASELINES"):
        return os.environ["FLOW_BASELINES"]
    root = benchmarks_dir(benchmarks)
    return str(root.parent / "baselines") if root is not None and (root.parent / "baselines").is_dir() else None


def variant_config(v: Variant, base: RunConfig, choice: PresetChoice, method: str) -> RunConfig:
    """The run configuration of one column: its method, options, checkpoint and seed count."""
    opts = dict(v.options)
    if v.method in MODEL_METHODS:
        opts.update(choice.method_options)
    ckpt = str((choice.checkpoints / f"{v.checkpoint}.pt").resolve()) if v.checkpoint else base.ckpt
    if v.method not in MODEL_METHODS:
        ckpt = None
    seeds = min(choice.seeds, v.seeds) if v.seeds else choice.seeds
    return replace(base, method=method, options=opts, ckpt=ckpt, seeds=seeds)


def plan_cells(preset: Preset, designs: list[tuple[str, str]], base: RunConfig, choice: PresetChoice
               ) -> list[Cell]:
    """(design name, runner ref) x chosen columns -> cells; a `pl:` file that is not there is a skip."""
    cells = []
    for name, ref in designs:
        for col in choice.columns:
            v = preset.variant(col)
            cell = Cell(name, ref, v)
            method = v.run_method(name, choice.baselines)
            if method is None:
                cell.skip = "the paper's figures only (not run by the flow)"
            elif method.startswith("pl:") and not Path(method[3:]).is_file():
                cell.skip = f"no placement file {method[3:]}"
            else:
                cell.method, cell.cfg = method, resolve(variant_config(v, base, choice, method))
            cells.append(cell)
    return cells


def missing_tasks(cells: list[Cell], force: bool) -> list[tuple[str, RunConfig, int]]:
    """The (ref, cfg, seed) tasks without a finished metrics.json (all of them with --force)."""
    from flow.tables import is_complete

    return [(c.ref, c.cfg, s) for c in cells if c.cfg for s in c.seeds()
            if force or not is_complete(c.folder(s), c.cfg.placer)]
