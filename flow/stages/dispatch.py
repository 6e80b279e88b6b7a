"""Dispatch seeds: here, one after the other, or on Dask (flow.stages.grid); either way each seed runs
through :func:`flow.stages.runner.run_task`, the one function that runs a seed and writes its metrics.json."""

from __future__ import annotations

from pathlib import Path

from flow.stages.context import RunConfig, SeedOutcome
from flow.stages.folders import check_writable
from flow.stages.runner import Echo, resolve, run_task, seed_threads


def run_tasks(tasks: list[tuple[str, RunConfig, int]], jobs: int = 1, echo: Echo | None = None,
              progress: bool = False, scheduler: str | None = None) -> list[SeedOutcome]:
    """Run (design_ref, resolved cfg, seed) tasks: here, one after the other, when jobs is 1 and there is
    no scheduler; else on Dask, one task per seed (flow.stages.grid)."""
    for out in sorted({str(cfg.out) for _, cfg, _ in tasks}):
        check_writable(Path(out))
    if jobs > 1 or scheduler:
        from flow.stages.grid import run_grid

        return run_grid(tasks, jobs=jobs, scheduler=scheduler, echo=echo, progress=progress)
    from flow.stages.progress import GridProgress

    results: list[SeedOutcome] = []
    threads = tasks[0][1].threads if tasks else 1
    with GridProgress(len(tasks), progress) as view, seed_threads(threads):
        for ref, cfg, seed in tasks:
            view.set_running(1)
            results.append(run_task(ref, cfg, seed, echo=echo))
            view.finished(results[-1].status == "ok")
    return sorted(results, key=lambda r: (r.design, r.method, r.seed))


def run_seeds(design_ref: str, cfg: RunConfig, jobs: int = 1, echo: Echo | None = None,
              scheduler: str | None = None) -> list[SeedOutcome]:
    cfg = resolve(cfg)
    return run_tasks([(design_ref, cfg, s) for s in cfg.seed_list()], jobs=jobs, echo=echo, scheduler=scheduler)
