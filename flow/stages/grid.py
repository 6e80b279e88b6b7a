"""The seed grid on Dask distributed: one task per seed of one (design, method).

`--jobs N` (N > 1) starts a `LocalCluster` of N worker processes with one thread each; `--scheduler
ADDRESS` (tcp://host:port, or a scheduler JSON file) uses an existing cluster, e.g. one that
dask-jobqueue started on SLURM or PBS (README, "The grid on Dask"). Resume is the stage manifests'
business: a seed whose worker died is rerun by Dask on another worker (up to ALLOWED_FAILURES deaths)
and its `run_seed` skips the stages that finished; a task that raised is retried RETRIES times.
Workers must see the client's files at the same paths: every worker checks them before the grid and
before each seed (flow.stages.grid_worker).
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from flow.errors import FlowError
from flow.stages.context import RunConfig, SeedOutcome
from flow.stages.folders import failed_outcome, seed_dir
from flow.stages.grid_worker import missing_paths, seed_task, visibility_error
from flow.stages.progress import GridProgress

Task = tuple[str, RunConfig, int]
Echo = Callable[[str], None]
RETRIES = 2  # a task that raised (not a failed seed: run_seed records those) runs again
ALLOWED_FAILURES = 3  # a seed whose worker died this many times more is given up (KilledWorker)
# NO_TRIM: Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which also fixes glibc's mmap
# threshold: the built-in placer on ibm01 then spends 6.8 s in the kernel instead of 0.7 s and its place
# stage takes 21 s instead of 12 s (one worker, this machine). The LocalCluster unsets it.


@contextmanager
def grid_client(jobs: int, scheduler: str | None = None) -> Iterator:
    """A Dask client: of the cluster at `scheduler`, else of a LocalCluster of `jobs` single-thread
    worker processes (closed on exit)."""
    with _dask_logs_at_flow_level():
        if scheduler:
            with _remote_client(scheduler) as client:
                yield client
        else:
            with _local_client(jobs) as client:
                yield client


@contextmanager
def _remote_client(scheduler: str) -> Iterator:
    from distributed import Client

    is_file = "://" not in scheduler
    if is_file and not Path(scheduler).is_file():  # Dask would wait for the file to appear, silently
        raise FlowError(f"--scheduler {scheduler}: no such scheduler file (give a file Dask's scheduler wrote, "
                        "or an address tcp://host:port)")
    kw = {"scheduler_file": scheduler} if is_file else {"address": scheduler}
    try:
        client = Client(**kw, timeout="30s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise FlowError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler ({exc})") from exc
    with client:
        yield client


@contextmanager
def _local_client(jobs: int) -> Iterator:
    import dask
    from distributed import Client, LocalCluster

    conf = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
            "distributed.scheduler.worker-saturation": 1.0,  # one seed per worker at a time, none queued there
            "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}  # see NO_TRIM
    with dask.config.set(conf), LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                             silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


@contextmanager
def _dask_logs_at_flow_level() -> Iterator[None]:
    """The scheduler's and nannies' INFO lines (this process) only when the flow logs INFO (`flow -v`)."""
    import distributed  # noqa: F401  (importing it sets its loggers' levels: set ours after)

    log = logging.getLogger("distributed")
    old = log.level
    log.setLevel(max(logging.getLogger().getEffectiveLevel(), logging.INFO))
    try:
        yield
    finally:
        log.setLevel(old)


def dashboard_line(client) -> str:
    link = client.dashboard_link
    if not link:
        return "Dask: no dashboard"
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return f"Dask dashboard: {link} (its plots need `pip install bokeh`)"
    return f"Dask dashboard: {link}"


def portable(task: Task) -> Task:
    """Paths the worker gets as absolute paths: the runs folder, the benchmarks folder, a design path."""
    from flow.bookshelf.locate import benchmarks_dir

    ref, cfg, seed = task
    bench = benchmarks_dir(cfg.benchmarks)
    cfg = replace(cfg, out=Path(cfg.out).resolve(), benchmarks=str(bench.resolve()) if bench else None)
    return (str(Path(ref).resolve()) if Path(ref).exists() else ref), cfg, seed


def needed_paths(ref: str, cfg: RunConfig) -> list[str]:
    """The files a seed reads: the .aux and the files it names, the method's input files, the checkpoint."""
    from flow.bookshelf.locate import find_aux
    from flow.bookshelf.reader import read_aux
    from flow.methods.registry import get_method

    aux = find_aux(ref, cfg.benchmarks)
    paths = [str(aux)] + [str(p) for k, p in read_aux(aux).items() if p is not None and ":" not in k]
    paths += [str(p) for p in getattr(get_method(cfg.method), "input_files", [])]
    if cfg.method.startswith("pl:"):
        paths.append(cfg.method[3:])
    if cfg.ckpt and Path(cfg.ckpt).is_file():
        paths.append(cfg.ckpt)
    return list(dict.fromkeys(paths))


def preflight(client, paths: list[str], outs: list[str]) -> None:
    """Every worker sees every path (a FlowError naming the worker and the path otherwise)."""
    seen = client.run(_check_here, paths, outs)
    bad = [visibility_error(problems, f"worker {addr} (host {host})") for addr, (host, problems) in seen.items()
           if problems]
    if bad:
        raise FlowError("\n".join(bad))


def _check_here(paths: list[str], outs: list[str]) -> tuple[str, list[str]]:
    import socket

    return socket.gethostname(), missing_paths(paths, outs)


def run_grid(tasks: list[Task], jobs: int = 2, scheduler: str | None = None, echo: Echo | None = None,
             progress: bool = False) -> list[SeedOutcome]:
    """Run (design_ref, resolved cfg, seed) tasks on Dask, one task per seed; outcomes sorted."""
    if not tasks:
        return []
    tasks = [portable(t) for t in tasks]
    paths = {(ref, cfg.method): needed_paths(ref, cfg) for ref, cfg, _ in tasks}
    outs = sorted({str(cfg.out) for _, cfg, _ in tasks})
    for out in outs:
        Path(out).mkdir(parents=True, exist_ok=True)
    with grid_client(jobs, scheduler) as client, GridProgress(len(tasks), progress) as view:
        view.write(dashboard_line(client))
        preflight(client, sorted({p for ps in paths.values() for p in ps}), outs)
        token = uuid.uuid4().hex[:8]
        futures = {client.submit(seed_task, ref, cfg, seed, paths[(ref, cfg.method)], retries=RETRIES,
                                 key=_key(ref, cfg, seed, token)): (ref, cfg, seed)
                   for ref, cfg, seed in tasks}
        results = _collect(client, futures, view, echo)
    return sorted(results, key=lambda r: (r.design, r.method, r.seed))


def _key(ref: str, cfg: RunConfig, seed: int, token: str) -> str:
    """The task's name on the dashboard: seed-<design>/<method>/seed<k>-<grid token>."""
    folder = seed_dir(Path("."), Path(ref).stem, cfg.method, seed)
    return f"seed-{folder.as_posix()}-{token}"


def _collect(client, futures: dict, view: GridProgress, echo: Echo | None) -> list[SeedOutcome]:
    """Wait for the seeds, keeping the view current; a task that errored is a failed seed."""
    from distributed import wait

    pending, results = set(futures), []
    while pending:
        try:
            done, pending = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        for fut in done:
            r = fut.result() if fut.status == "finished" else _errored(fut, *futures[fut])
            results.append(r)
            view.finished(r.status == "ok")
            if echo:
                echo(f"{r.design} {r.method} seed{r.seed}: {r.status} {r.reason}".rstrip())
        view.set_running(_running(client, {f.key for f in pending}))
    return results


def _running(client, keys: set) -> int:
    """Seeds the workers are running now (the scheduler's processing tasks, at most a worker's threads)."""
    try:
        nthreads = client.nthreads()
        return sum(min(len(keys & set(ks)), nthreads.get(w, 1)) for w, ks in client.processing().items())
    except Exception:  # a view never stops the grid
        return 0


def _errored(fut, ref: str, cfg: RunConfig, seed: int) -> SeedOutcome:
    """The failed outcome of a task Dask gave up on (its worker kept dying, or it raised past its retries)."""
    exc = fut.exception() if fut.status == "error" else None
    reason = f"Dask task {fut.status}: {type(exc).__name__}: {exc}" if exc else f"Dask task {fut.status}"
    name = Path(ref).stem
    return failed_outcome(seed_dir(cfg.out, name, cfg.method, seed), name, cfg, seed, reason, stage="grid",
                          error=type(exc).__name__ if exc else "")
