"""What a Dask worker runs for the grid: the file check, and one seed of one (design, method).

Workers read the designs and write the runs through a filesystem they share with the client, at the
same paths; `missing_paths` is run on each worker before a seed (and on every worker before the grid),
so a worker that cannot see a file says which file and which worker instead of failing somewhere inside
a stage.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

from flow.stages.context import RunConfig, SeedOutcome
from flow.stages.folders import failed_outcome, seed_dir
from flow.stages.runner import run_task, seed_threads

SHARED_FS = ("the grid needs the design, method and runs files at the same paths on every worker "
             "(a shared filesystem; see README 'The grid on Dask')")


def where() -> str:
    """This worker's address and host (the client's host outside a worker)."""
    try:
        from distributed import get_worker

        address = get_worker().address
    except ValueError:
        address = "client"
    return f"worker {address} (host {socket.gethostname()})"


def missing_paths(paths: list[str], writable: list[str]) -> list[str]:
    """The paths this process cannot see (or, for `writable`, cannot write), with why."""
    out = [f"{p}: not found" for p in paths if not Path(p).exists()]
    for d in writable:
        if not Path(d).is_dir():
            out.append(f"{d}: folder not found")
        elif not os.access(d, os.W_OK | os.X_OK):
            out.append(f"{d}: not writable")
    return out


def visibility_error(problems: list[str], worker: str) -> str:
    return f"{worker} cannot see {'; '.join(problems)}: {SHARED_FS}"


def seed_task(ref: str, cfg: RunConfig, seed: int, paths: list[str]) -> SeedOutcome:
    """Run (or resume, from the stage manifests) one seed on this worker, on one thread (torch and the
    placer's kernels: a worker is one core, so the workers do not fight, and a seed's numbers do not depend
    on where it ran; the nanny sets OMP/MKL/OPENBLAS to 1)."""
    with seed_threads(1):
        return _seed_task(ref, cfg, seed, paths)


def _seed_task(ref: str, cfg: RunConfig, seed: int, paths: list[str]) -> SeedOutcome:
    problems = missing_paths(paths, [str(cfg.out)])
    if problems:  # this worker cannot see the files (or write the runs folder): the seed fails, recorded
        name = Path(ref).stem
        return failed_outcome(seed_dir(cfg.out, name, cfg.method, seed), name, cfg, seed,
                              visibility_error(problems, where()), stage="grid")
    return run_task(ref, cfg, seed)
