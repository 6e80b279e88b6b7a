"""The five stages of a seed run. Each takes the previous stage's placement and returns a StageOut."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flow.design import Placement
from flow.errors import PlacementError
from flow.methods.base import capabilities, places_cells
from flow.stages.repair import outside_core

if TYPE_CHECKING:
    from flow.stages.context import SeedContext


@dataclass
class StageOut:
    placement: Placement | None
    effective: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)  # e.g. the metrics dict of `evaluate`


def _moved(a: Placement, b: Placement, mask: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    return mask & ((np.abs(a.x - b.x) > tol) | (np.abs(a.y - b.y) > tol))


# ----- sample ------------------------------------------------------------------------------------
def sample_request(ctx: SeedContext) -> dict:
    opts = {k: v for k, v in ctx.cfg.method_options().items() if v is not None}
    caps = capabilities(ctx.method)
    if caps.uses_placer:
        opts.update(placer=ctx.placer, placer_params=ctx.cfg.placer_params, timeout=ctx.cfg.timeout)
    elif caps.uses_builtin_placer and ctx.cfg.placer_params:
        opts.update(placer_params=ctx.cfg.placer_params)
    if caps.warm_cells:  # whether the place stage can go on from the sample's own spread cells
        from flow.stages.placers import takes_warm_start

        opts.update(cell_placer_warm=takes_warm_start(ctx.placer))
    return {"method": ctx.cfg.method, "seed": ctx.seed, "device": ctx.device, "options": opts}


def run_sample(ctx: SeedContext, placement: Placement | None) -> StageOut:
    req = sample_request(ctx)
    work = ctx.folder / "sample"
    res = ctx.method.sample(ctx.design, seed=ctx.seed, device=ctx.device, work_dir=work, options=dict(req["options"]))
    p = res.placement
    d = ctx.design
    if len(p.x) != d.num_nodes:
        raise PlacementError(f"method {ctx.cfg.method!r} returned {len(p.x)} positions for {d.num_nodes} nodes")
    cells = places_cells(ctx.method) or "warm_cells" in res.info
    placed = d.movable & (d.macro_mask | (d.cell_mask if cells else False))
    if not (np.isfinite(p.x[placed]).all() and np.isfinite(p.y[placed]).all()):
        raise PlacementError(f"method {ctx.cfg.method!r} returned non-finite positions")
    # a method moves macros only; pads keep the design's position unless it says otherwise (pl: as-given)
    if res.info.get("pads_applied", 0) == 0:
        pads = d.pad_mask
        p = p.copy()
        p.x[pads], p.y[pads], p.orient[pads] = d.placement.x[pads], d.placement.y[pads], d.placement.orient[pads]
    return StageOut(p, dict(res.params), dict(res.info))


# ----- legalize ----------------------------------------------------------------------------------
def by_method(ctx: SeedContext) -> str | None:
    """Why the legalize and place stages pass the sample through, or None when they run."""
    if not places_cells(ctx.method):
        return None
    placer = f" by {ctx.placer}" if capabilities(ctx.method).uses_placer else ""
    return (f"method {ctx.cfg.method!r} placed macros and cells together{placer} in its sample stage "
            f"(legalized and detail-placed there); not moved again")


def passed_through(ctx: SeedContext, placement: Placement) -> StageOut:
    return StageOut(placement, {}, {"passed_through": True, "placed_by": "sample", "note": by_method(ctx)})


def unless_placed(tool: str, run: Callable, request: Callable, code: Callable) -> tuple[Callable, Callable, Callable]:
    """A stage's (run, request, code), passing the sample through instead (request ``{tool: None}``, no
    code) for a method that placed macros and cells itself (:func:`by_method`)."""
    def run_or_pass(ctx: SeedContext, placement: Placement) -> StageOut:
        return passed_through(ctx, placement) if by_method(ctx) else run(ctx, placement)

    def request_or_pass(ctx: SeedContext) -> dict:
        return {tool: None, "done_by": "sample"} if by_method(ctx) else request(ctx)

    def code_or_none(ctx: SeedContext) -> tuple[str, ...]:
        return () if by_method(ctx) else code(ctx)

    return run_or_pass, request_or_pass, code_or_none


def legalize_request(ctx: SeedContext) -> dict:
    return {"legalizer": "legalize_macros"}


def run_legalize(ctx: SeedContext, placement: Placement) -> StageOut:
    from flow.macrolegal import legalize_macros

    res = legalize_macros(ctx.design, placement)
    info = {"displacement_total": float(res.displacement_total), "displacement_max": float(res.displacement_max),
            "moved": int(res.moved), "seconds": float(res.seconds)}
    outside = outside_core(ctx.design, placement)
    if outside:
        info["outside_core"] = outside
        worst = ", ".join(f"{n} by {dist:.6g}" for n, dist in outside[:5])
        more = f" (and {len(outside) - 5} more)" if len(outside) > 5 else ""
        info["warnings"] = [f"{len(outside)} macros sampled outside the core were legalized back into it: "
                            f"{worst}{more}"]
    return StageOut(res.placement, {"movable": "macro_mask & movable"}, info)


# ----- place -------------------------------------------------------------------------------------
def warm_cells(ctx: SeedContext) -> dict | None:
    """The sample's own cell start, when its method spread the cells around its macros and hands them on
    (its info's ``warm_cells``: the density weight the cells' global placement goes on from), else None."""
    warm = ctx.stage_info.get("sample", {}).get("warm_cells")
    return warm if isinstance(warm, dict) and "density_weight" in warm else None


def place_request(ctx: SeedContext) -> dict:
    req = {"placer": ctx.placer, "seed": ctx.seed, "device": ctx.device, "placer_params": ctx.cfg.placer_params,
           "timeout": ctx.cfg.timeout}
    warm = warm_cells(ctx)
    return req if warm is None else {**req, "cells_start": "sample", "density_weight": warm["density_weight"]}


def run_place(ctx: SeedContext, placement: Placement) -> StageOut:
    from flow.stages.placers import place_cells

    d = ctx.design
    warm = warm_cells(ctx)
    out, params, info = place_cells(d, placement, placer=ctx.placer, seed=ctx.seed, device=ctx.device,
                                    work_dir=ctx.folder / "place", placer_params=dict(ctx.cfg.placer_params),
                                    timeout=ctx.cfg.timeout,
                                    warm_weight=None if warm is None else float(warm["density_weight"]))
    moved = _moved(out, placement, d.macro_mask | d.fixed)
    if moved.any():
        raise PlacementError(f"placer {ctx.placer!r} moved {int(moved.sum())} fixed macros/pads, e.g. "
                             f"{d.node_names[np.flatnonzero(moved)[0]]!r}")
    info = {"placer": ctx.placer, "placer_reason": ctx.placer_reason, **info}
    return StageOut(out, params, info)


# ----- finalize ----------------------------------------------------------------------------------
def _placer_evidence(ctx: SeedContext) -> str:
    """The placer's own verdict of an illegal result (DREAMPlace's log line), if the run recorded one."""
    for st in ("sample", "place"):
        lines = ctx.stage_info.get(st, {}).get("dreamplace_illegal")
        if lines:
            return f"DREAMPlace's log ({ctx.stage_info[st].get('dreamplace_log')}): {lines[0]}"
    return ""


def run_finalize(ctx: SeedContext, placement: Placement) -> StageOut:
    from flow.stages.repair import repair

    d = ctx.design
    pads = _moved(placement, d.placement, d.pad_mask)
    if pads.any():
        raise PlacementError(f"{int(pads.sum())} pads moved, e.g. {d.node_names[np.flatnonzero(pads)[0]]!r}")
    from flow.metrics import check_legality

    rep = check_legality(d, placement)
    if rep.legal:
        return StageOut(placement, {}, {"legal": True, "repaired": False})
    before = rep.found()
    evidence = _placer_evidence(ctx)
    ctx.log.warning("finalize: not legal (%s); repairing", before)
    macros = bool(ctx.stage_info.get("place", {}).get("passed_through"))  # the placer's own macros
    fixed, report = repair(d, placement, before, ctx.seed, evidence, macros=macros)
    rep2 = check_legality(d, fixed)
    if not rep2.legal:
        raise PlacementError(f"final placement still not legal after repair: {rep2.found()}"
                             + (f"; {evidence}" if evidence else ""))
    warn = (f"illegal placement ({before}) repaired by {report['method']}: {report['macros_moved']} macros moved"
            f"{_macro_moves(report)}, {report['cells_moved']} cells moved, "
            f"displacement total {report['displacement_total']:.6g} max {report['displacement_max']:.6g}; "
            f"HPWL {report['hpwl_before']:.6g} -> {report['hpwl_after']:.6g}")
    return StageOut(fixed, {}, {"legal": True, "repaired": True, "violations_before_repair": before,
                                "repair": report, "warnings": [warn]})


def _macro_moves(report: dict) -> str:
    if not report.get("macros_moved"):
        return ""
    return (f" (displacement total {report['macro_displacement_total']:.6g} max "
            f"{report['macro_displacement_max']:.6g})")


# ----- evaluate ----------------------------------------------------------------------------------
def _evaluate(design, placement) -> dict:
    from flow.metrics import evaluate

    return dict(evaluate(design, placement))


def run_evaluate(ctx: SeedContext, placement: Placement) -> StageOut:
    from flow.stages.manifest import jsonable

    ev = jsonable(_evaluate(ctx.design, placement))
    st = ctx.stage_info
    sample, leg, place, fin = (st.get(k, {}) for k in ("sample", "legalize", "place", "finalize"))
    legal = ev.get("legal")
    metrics = {
        "status": "ok",
        "design": ctx.design.name,
        "method": ctx.cfg.method,
        "seed": ctx.seed,
        "hpwl": ev.get("hpwl"),
        "hpwl_weighted": ev.get("hpwl_weighted"),
        "macro_hpwl": ev.get("macro_hpwl"),
        "legal": legal if legal is not None else fin.get("legal"),
        "placer": ctx.placer,
        "placer_reason": ctx.placer_reason,
        "device": ctx.device,
        "macro_displacement_total": leg.get("displacement_total"),
        "macro_displacement_max": leg.get("displacement_max"),
        "macros_moved_by_legalizer": leg.get("moved"),
        "repaired_in_finalize": fin.get("repaired"),
        "placed_by": "sample" if place.get("passed_through") else "place",
        "congestion": ev.get("congestion"),
        "gp_converged": place.get("gp_converged"),
        "gp_overflow": place.get("gp_overflow"),
        "threads": _placer_threads(place),
        "stage_seconds": dict(ctx.stage_seconds),
        "total_seconds": float(sum(ctx.stage_seconds.values())),
        "versions": ctx.versions(),
        "input_hashes": ctx.input_hashes(),
        "method_info": sample,
        "place_info": place,
        "evaluation": ev,
    }
    if fin.get("repaired"):
        metrics["repair"] = fin.get("repair", {})
        metrics["violations_before_repair"] = fin.get("violations_before_repair", {})
    if "dreamplace_whpwl" in place:
        metrics["dreamplace_whpwl"] = place["dreamplace_whpwl"]
    if "dreamplace_whpwl" in sample:
        metrics["dreamplace_whpwl_mixed"] = sample["dreamplace_whpwl"]
        if place.get("passed_through"):  # DREAMPlace's own figure for the run that made the final placement
            metrics["dreamplace_whpwl"] = sample["dreamplace_whpwl"]
    for st in (sample, place):
        if st.get("dreamplace_illegal"):
            metrics["dreamplace_illegal"] = st["dreamplace_illegal"]
    if "macros_missed" in sample:
        metrics["macros_missed"] = sample["macros_missed"]
    return StageOut(None, {}, {"hpwl": metrics["hpwl"], "legal": metrics["legal"]}, {"metrics": metrics})


def placer_code(ctx: SeedContext) -> tuple[str, ...]:
    """The code of the cell placer this seed runs."""
    return ("flow.dreamplace",) if ctx.placer == "dreamplace" else ("flow.placer",)


def sample_code(ctx: SeedContext) -> tuple[str, ...]:
    """The code a sample stage depends on: the method's module (a plug-in's whole package), and the
    placer it runs for a method that runs one (`dreamplace-mixed`)."""
    mod = type(ctx.method).__module__
    own = (mod,) if mod.startswith("flow.") else (mod.split(".")[0],)
    caps = capabilities(ctx.method)
    if caps.uses_placer:
        return own + placer_code(ctx)
    return own + ("flow.placer",) if caps.uses_builtin_placer else own


def legalize_code(ctx: SeedContext) -> tuple[str, ...]:
    return ("flow.macrolegal",)


def default_stages():
    from flow.stages.context import Stage
    from flow.stages.folders import STAGE_OUTPUTS

    return (
        Stage(1, "sample", STAGE_OUTPUTS["sample"], run_sample, sample_request, sample_code, method_inputs=True),
        Stage(2, "legalize", STAGE_OUTPUTS["legalize"], *unless_placed("legalizer", run_legalize, legalize_request,
                                                               legalize_code)),
        Stage(3, "place", STAGE_OUTPUTS["place"], *unless_placed("placer", run_place, place_request, placer_code)),
        Stage(4, "finalize", STAGE_OUTPUTS["finalize"], run_finalize, lambda ctx: {"repair": repair_method()},
              lambda ctx: ("flow.metrics", "flow.placer", "flow.stages.repair")),
        Stage(5, "evaluate", STAGE_OUTPUTS["evaluate"], run_evaluate,
              lambda ctx: {"evaluator": "flow.metrics.evaluate"}, lambda ctx: ("flow.metrics",), after_manifests=True),
    )


def repair_method() -> str:
    from flow.stages.repair import REPAIR

    return REPAIR


def output_path(folder: Path, stage) -> Path:
    return folder / stage.output


def _placer_threads(place_info: dict) -> int:
    """The threads the cells' placer ran on (its place stage's record; a method that places the cells
    itself: the built-in kernels' count now, flow.placer.threads)."""
    from flow.placer.threads import current_threads

    n = place_info.get("threads")
    return int(n) if isinstance(n, int) else current_threads()
