"""The grid planner: designs x columns x seeds on a base RunConfig -> the seed tasks still to run.

Every (design, column) becomes a `Cell`: the method string and the resolved RunConfig it runs with, or why
it does not run. `missing_tasks` turns cells into the (ref, cfg, seed) tasks whose seed is not finished, and
`is_finished` is the one place that decides that. `flow table` (flow.tables), the presets (`flow paper`,
flow.presets.plan) and `macrodiff bench` all plan here and dispatch with flow.stages.dispatch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from flow.stages.context import RunConfig, SeedOutcome
from flow.stages.dispatch import run_tasks
from flow.stages.folders import METRICS, seed_dir, stage_file
from flow.stages.manifest import read_metrics
from flow.stages.runner import resolve

Task = tuple[str, RunConfig, int]  # (design ref the runner loads, resolved cfg, seed)
# (design name, column) -> the column's RunConfig for that design (not yet resolved), or why it does not run
Configure = Callable[[str, str], "RunConfig | str"]


@dataclass
class Cell:
    """One (design, column) of a grid: what it runs (method, resolved cfg) or why not (skip)."""

    design: str  # the design's name (its .aux stem): the runs folder's first level
    ref: str  # what the runner loads (a name or an .aux path)
    column: str  # the column's name in its grid (a method, a preset column, a bench column)
    method: str | None = None  # None: not run (see skip)
    cfg: RunConfig | None = None
    skip: str = ""

    def seeds(self) -> list[int]:
        return self.cfg.seed_list() if self.cfg else []

    def folder(self, seed: int) -> Path:
        return seed_dir(self.cfg.out, self.design, self.method, seed)


def design_pairs(refs: list[str], benchmarks: str | None) -> list[tuple[str, str]]:
    """(design name, ref) for each design ref: the name is its .aux's stem."""
    from flow.bookshelf.locate import find_aux

    return [(find_aux(r, benchmarks).stem, r) for r in refs]


def plan_grid(designs: list[tuple[str, str]], columns: list[str], configure: Configure) -> list[Cell]:
    """One cell per (design, column), designs outer: `configure` gives its RunConfig (resolved here, once per
    distinct configuration) or why it does not run."""
    cells, resolved = [], {}
    for name, ref in designs:
        for col in columns:
            got = configure(name, col)
            if isinstance(got, str):
                cells.append(Cell(name, ref, col, skip=got))
                continue
            key = repr(got)
            if key not in resolved:
                resolved[key] = resolve(got)
            cells.append(Cell(name, ref, col, got.method, resolved[key]))
    return cells


def method_grid(designs: list[tuple[str, str]], methods: list[str], base: RunConfig) -> list[Cell]:
    """flow table's grid: each column is a method as given, on the base config."""
    return plan_grid(designs, methods, lambda _name, method: replace(base, method=method))


def is_finished(folder: Path, cfg: RunConfig) -> bool:
    """THE test of a finished seed: its metrics.json says ok under the same placer and its evaluate stage's
    manifest exists. A finished seed is never run again (unless --force)."""
    m = read_metrics(Path(folder) / METRICS)
    return bool(m.get("status") == "ok" and m.get("placer") == cfg.placer
                and stage_file(folder, "evaluate", "manifest").exists())


def missing_tasks(cells: list[Cell], force: bool = False) -> list[Task]:
    """The (ref, cfg, seed) tasks of every cell that runs whose seed is not finished (all of them with force)."""
    return [(c.ref, c.cfg, s) for c in cells if c.cfg for s in c.seeds()
            if force or not is_finished(c.folder(s), c.cfg)]


def run_missing(cells: list[Cell], force: bool = False, *, jobs: int = 1, progress: bool = True,
                scheduler: str | None = None) -> list[SeedOutcome]:
    """Run the missing tasks (here, or on Dask with jobs > 1 or a scheduler); the outcomes of those only."""
    tasks = missing_tasks(cells, force)
    return run_tasks(tasks, jobs=jobs, progress=progress, scheduler=scheduler) if tasks else []
