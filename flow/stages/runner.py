"""A small declarative stage runner with manifests and resume (after SiliconCompiler's node manifests).

Per seed, in `<out>/<design>/<method>/seed<k>/`: for each stage `NN-<stage>.pl` (or `metrics.json`),
`NN-<stage>.json` (effective parameters, from `flow/templates/stage_<stage>.json.j2`), `NN-<stage>.png`
and `NN-<stage>.manifest.json` (inputs + sha256, request parameters, outputs + sha256, seconds, info),
and `run.log`. The manifest is written last, after every output was written then renamed, so an
interrupted stage leaves nothing that looks finished. A stage whose manifest matches its current
inputs and parameters and whose outputs are intact is skipped; otherwise the log says why it reruns.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from flow.bookshelf import read_placement, write_pl
from flow.design import Design, Placement
from flow.errors import FlowError
from flow.stages.context import RunConfig, SeedContext, SeedOutcome, Stage
from flow.stages.folders import METRICS, check_writable, failed_outcome, safe_name, seed_dir  # noqa: F401
from flow.stages.manifest import jsonable, read_json, read_metrics, sha256_file, why_rerun, write_json
from flow.stages.render import render_json
from flow.stages.steps import default_stages

Echo = Callable[[str], None]


def default_device() -> str:
    from flow.device import resolve_device

    return resolve_device(None).type


def _seed_logger(folder: Path, key: str) -> tuple[logging.Logger, logging.Handler]:
    folder.mkdir(parents=True, exist_ok=True)
    log = logging.getLogger(f"flow.run.{key}")
    log.setLevel(logging.INFO)
    log.propagate = False
    handler = logging.FileHandler(folder / "run.log")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    return log, handler


def _plot(ctx: SeedContext, stage: Stage, placement: Placement, legal: bool | None = None) -> None:
    """The stage's picture; legality as the stage found it (finalize checks it once), never recomputed."""
    from flow.plot import plot_placement

    final = ctx.folder / f"{stage.tag}.png"
    title = f"{ctx.design.name} {ctx.cfg.method} seed{ctx.seed}: {stage.name}"
    try:
        from flow.metrics import hpwl

        plot_placement(ctx.design, placement, final, title=title, hpwl=hpwl(ctx.design, placement),
                       legal="unchecked" if legal is None else bool(legal))  # atomic
    except Exception as exc:  # a picture never fails a seed
        ctx.log.warning("%s: picture failed: %s", stage.name, exc)


def _clear_temps(folder: Path, log: logging.Logger) -> None:
    """Remove the temp files (`.<name>.*.tmp`) of an atomic write a killed run left in the seed folder."""
    for tmp in sorted(folder.glob(".*.tmp")):
        tmp.unlink(missing_ok=True)
        log.warning("removed %s, left by an interrupted run", tmp.name)


def _read_back(design: Design, path: Path) -> Placement:
    p = read_placement(path, design)
    p.fixed_flag = design.placement.fixed_flag.copy()
    return p


def run_seed(design: Design, cfg: RunConfig, seed: int, *, echo: Echo | None = None, stages=None) -> SeedOutcome:
    """Run (or resume) every stage of one seed; a FlowError fails the seed, recorded in metrics.json."""

    stages = stages or default_stages()
    folder = seed_dir(cfg.out, design.name, cfg.method, seed)
    say = echo or (lambda s: None)
    with seed_lock(folder) as holder:
        if holder:  # another run writes this seed folder: touch nothing
            reason = f"seed folder {folder} is being written by {holder}; wait for it, or use another --out"
            say(f"seed{seed}: BUSY ({reason})")
            return SeedOutcome(design.name, cfg.method, seed, folder, "busy", {"status": "busy", "reason": reason},
                               reason=reason)
        return _run_locked(design, cfg, seed, folder, stages, say)


@contextmanager
def seed_lock(folder: Path) -> Iterator[str | None]:
    """An exclusive lock on a seed folder for as long as a run writes it (``folder/.lock``, flock):
    yields None when this process holds it, else who holds it (pid, host, since when)."""
    import fcntl
    import socket

    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            yield f.read().strip() or "another process"
            return
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()} on {socket.gethostname()} since {time.strftime('%Y-%m-%dT%H:%M:%S')}\n")
        f.flush()
        try:
            yield None
        finally:
            f.truncate(0)
            fcntl.flock(f, fcntl.LOCK_UN)


def _run_locked(design: Design, cfg: RunConfig, seed: int, folder: Path, stages, say: Echo) -> SeedOutcome:
    """run_seed once this process holds the seed folder's lock."""
    from flow.methods.registry import get_method

    log, handler = _seed_logger(folder, f"{design.name}.{folder.parent.name}.seed{seed}")
    _clear_temps(folder, log)
    out = SeedOutcome(design.name, cfg.method, seed, folder, "ok", {})
    try:
        log.info("=== %s method=%s seed=%d placer=%s (%s) device=%s", design.name, cfg.method, seed, cfg.placer,
                 cfg.placer_reason, cfg.device)
        ctx = SeedContext(design, cfg, seed, cfg.device or "cpu", folder, get_method(cfg.method), cfg.placer,
                          cfg.placer_reason, log)
        placement: Placement | None = design.placement
        prev: Path | None = None
        for st in stages:
            out.stage = st.name
            placement = _run_stage(ctx, st, prev, placement, out, say, tuple(stages[: stages.index(st)]))
            prev = folder / st.output
        out.metrics = read_metrics(folder / METRICS)
    except Exception as exc:  # a failed seed does not stop the others
        kind = "error" if isinstance(exc, FlowError) else "internal error"
        reason = f"{kind} in {out.stage}: {exc}"
        log.error("seed failed: %s\n%s", reason, traceback.format_exc())
        out = failed_outcome(folder, design.name, cfg, seed, reason, stage=out.stage, error=type(exc).__name__)
        say(f"seed{seed}: FAILED ({reason})")
    finally:
        log.removeHandler(handler)
        handler.close()
    return out


def _run_stage(ctx: SeedContext, st: Stage, prev: Path | None, placement: Placement | None, out: SeedOutcome,
               say: Echo, earlier: tuple[Stage, ...] = ()) -> Placement | None:
    """Run or skip one stage; returns its placement (None when skipped: read back lazily)."""
    folder, design = ctx.folder, ctx.design
    inputs = {k: v for k, v in ctx.input_hashes().items() if k.startswith("design.") or st.method_inputs}
    if prev is not None:
        inputs[prev.name] = sha256_file(prev)
    for mod in st.code(ctx) if st.code else ():
        digest = code_hash(mod)
        if digest:
            inputs[f"code:{mod}"] = digest
    if st.after_manifests:
        for m in (folder / f"{e.tag}.manifest.json" for e in earlier):
            if m.is_file():
                inputs[m.name] = sha256_file(m)
    request = jsonable(st.request(ctx))
    man_path = folder / f"{st.tag}.manifest.json"
    reason = why_rerun(man_path, inputs, request, folder, ctx.cfg.force)
    if reason is None:
        man = read_json(man_path) or {}
        ctx.stage_info[st.name] = man.get("info", {})
        ctx.stage_seconds[st.name] = float(man.get("seconds", 0.0))
        ctx.log.info("%s: skipped (outputs present, inputs and params unchanged)", st.name)
        say(f"seed{ctx.seed}: {st.name:8s} skipped (unchanged)")
        out.skipped.append(st.name)
        return None
    ctx.log.info("%s: running, because %s", st.name, reason)
    if placement is None and prev is not None and prev.suffix == ".pl":
        placement = _read_back(design, prev)
    man_path.unlink(missing_ok=True)
    t0, c0 = time.perf_counter(), cpu_seconds()
    res = st.run(ctx, placement)
    seconds, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    for w in res.info.get("warnings", []):  # what a stage dropped or repaired: the user sees it
        ctx.log.warning("%s: %s", st.name, w)
        print(f"warning: {design.name} {ctx.cfg.method} seed{ctx.seed} {st.name}: {w}", file=sys.stderr, flush=True)
    outputs = {}
    target = folder / st.output
    if res.placement is not None:
        write_pl(target, design, res.placement)
    else:
        times = {**ctx.stage_seconds, st.name: seconds}
        write_json(target, {**res.extra.get("metrics", {}), "stage_seconds": times,
                            "total_seconds": float(sum(times.values()))})
    outputs[target.name] = sha256_file(target)
    params_file = folder / f"{st.tag}.json"
    from flow.bookshelf.text import atomic_write_text

    text = render_json(f"stage_{st.name}.json.j2", design=design.name, method=ctx.cfg.method, seed=ctx.seed,
                       device=ctx.device, request=request, placer_reason=ctx.placer_reason,
                       effective=jsonable(res.effective), info=jsonable(res.info))
    atomic_write_text(params_file, text)
    outputs[params_file.name] = sha256_file(params_file)
    if ctx.cfg.plots and res.placement is not None:
        _plot(ctx, st, res.placement, res.info.get("legal"))
    write_json(man_path, {"stage": st.name, "status": "done", "inputs": inputs, "params": request,
                          "outputs": outputs, "seconds": seconds, "info": jsonable(res.info),
                          "cpu_seconds": cpu, **machine_load(),
                          "finished": time.strftime("%Y-%m-%dT%H:%M:%S")})
    ctx.stage_info[st.name] = jsonable(res.info)
    ctx.stage_seconds[st.name] = seconds
    ctx.log.info("%s: done in %.2f s %s", st.name, seconds, _brief(res.info))
    say(f"seed{ctx.seed}: {st.name:8s} done in {seconds:.2f} s ({reason})")
    out.ran.append(st.name)
    return res.placement


def cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and of its finished children (an external placer)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def machine_load() -> dict:
    """What a stage's time depends on besides its work: the placer's threads (flow.placer.threads), torch's
    and the load average."""
    from flow.placer.threads import current_threads

    torch = sys.modules.get("torch")
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {"threads": current_threads(), "torch_threads": torch.get_num_threads() if torch else None,
            "load_avg": list(load) if load else None}


def code_hash(module: str) -> str | None:
    """sha256 over the .py sources of a module (all of a package's), None if it cannot be found."""
    import hashlib
    import importlib.util

    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    origin = Path(spec.origin)
    files = sorted(origin.parent.rglob("*.py")) if origin.name == "__init__.py" else [origin]
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(origin.parent)).encode())
        h.update(bytes.fromhex(sha256_file(f)))
    return h.hexdigest()


def _brief(info: dict) -> str:
    keys = ("format", "macros_placed", "macros_missed", "displacement_total", "placer", "legal", "hpwl")
    return " ".join(f"{k}={info[k]}" for k in keys if k in info)


# ----- several seeds ---------------------------------------------------------------------------------
_DESIGNS: dict[tuple[str, str | None], Design] = {}


def load_cached(design_ref: str, benchmarks: str | None) -> Design:
    from flow.bookshelf.locate import load_design

    key = (str(design_ref), benchmarks)
    if key not in _DESIGNS:
        _DESIGNS[key] = load_design(design_ref, benchmarks)
    return _DESIGNS[key]


def keep_loaded(design_ref: str, benchmarks: str | None, aux: Path, geometry: Design) -> None:
    """Give load_cached the design `design_ref` (`aux`) from `geometry`, read without its netlist (flow
    run's ISPD2005 check), and its netlist: the .nodes, .scl and .pl are not read a second time. A
    netlist that fails to read is left to load_cached (the seed then fails, with its metrics.json)."""
    from flow.bookshelf.reader import read_netlist

    try:
        _DESIGNS[(str(design_ref), benchmarks)] = read_netlist(aux, geometry)
    except FlowError:
        pass


def run_task(design_ref: str, cfg: RunConfig, seed: int, *, echo: Echo | None = None) -> SeedOutcome:
    """THE way a seed runs, in-process or on a Dask worker: load the design (cached), then
    :func:`run_seed`; a design that fails to load fails this seed only, with its metrics.json."""
    try:
        design = load_cached(design_ref, cfg.benchmarks)
    except FlowError as exc:
        name = Path(str(design_ref)).stem
        reason = f"error in setup: {exc}"
        if echo:
            echo(f"seed{seed}: FAILED ({reason})")
        return failed_outcome(seed_dir(cfg.out, name, cfg.method, seed), name, cfg, seed, reason, stage="setup",
                              error=type(exc).__name__)
    return run_seed(design, cfg, seed, echo=echo)


def resolve(cfg: RunConfig) -> RunConfig:
    """Fill in the device and the placer (auto -> dreamplace or builtin, with the reason)."""
    from flow.methods.registry import get_method
    from flow.stages.placers import resolve_placer

    if cfg.method.startswith("pl:") and not Path(cfg.method[3:]).is_file():
        raise FlowError(f"{cfg.method[3:]}: placement file not found (method {cfg.method})")
    get_method(cfg.method)  # fail fast on an unknown or unimportable method
    placer, why = resolve_placer(cfg.placer) if not cfg.placer_reason else (cfg.placer, cfg.placer_reason)
    if placer == "builtin" and cfg.placer_params:
        from flow.placer.params import PlacerParams

        PlacerParams.from_dict(dict(cfg.placer_params))  # every key known, every value in range, before any work
    return replace(cfg, device=cfg.device or default_device(), placer=placer, placer_reason=why)


def seed_threads(threads: int | None):
    """Seeds run with torch on one thread (its reductions change with the thread count, so a seed's numbers
    would otherwise depend on --jobs and the machine's cores) and the placer's kernels on `threads`
    (flow.placer.threads: the same placement at every count)."""
    from flow.placer.threads import placer_threads

    return placer_threads(threads)
