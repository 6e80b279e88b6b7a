"""The five stages of a seed run. Each takes the previous stage's placement and returns a StageOut."""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flow.design import Design, Placement
from flow.errors import FlowError, PlacementError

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
    if getattr(ctx.method, "uses_placer", False):
        opts.update(placer=ctx.placer, placer_params=ctx.cfg.placer_params, timeout=ctx.cfg.timeout)
    return {"method": ctx.cfg.method, "seed": ctx.seed, "device": ctx.device, "options": opts}


def run_sample(ctx: SeedContext, placement: Placement | None) -> StageOut:
    req = sample_request(ctx)
    work = ctx.folder / "sample"
    res = ctx.method.sample(ctx.design, seed=ctx.seed, device=ctx.device, work_dir=work, options=dict(req["options"]))
    p = res.placement
    d = ctx.design
    if len(p.x) != d.num_nodes:
        raise PlacementError(f"method {ctx.cfg.method!r} returned {len(p.x)} positions for {d.num_nodes} nodes")
    macros = d.macro_mask & d.movable
    if not (np.isfinite(p.x[macros]).all() and np.isfinite(p.y[macros]).all()):
        raise PlacementError(f"method {ctx.cfg.method!r} returned non-finite macro positions")
    # a method moves macros only; pads keep the design's position unless it says otherwise (pl: as-given)
    if res.info.get("pads_applied", 0) == 0:
        pads = d.pad_mask
        p = p.copy()
        p.x[pads], p.y[pads], p.orient[pads] = d.placement.x[pads], d.placement.y[pads], d.placement.orient[pads]
    return StageOut(p, dict(res.params), dict(res.info))


# ----- legalize ----------------------------------------------------------------------------------
def run_legalize(ctx: SeedContext, placement: Placement) -> StageOut:
    try:
        from flow.macro_legalizer import legalize_macros
    except ImportError as exc:
        raise FlowError(f"the macro legalizer is not available in this build ({exc})") from exc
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


def outside_core(design: Design, placement: Placement) -> list[tuple[str, float]]:
    """(name, distance) of the movable macros not wholly inside the core, farthest first; the distance
    is how far the macro's box reaches past the core (x and y summed)."""
    d = design
    m = np.flatnonzero(d.macro_mask & d.movable)
    w, h = d.oriented_size(placement.orient)
    xl, yl, xh, yh = d.core
    x, y = placement.x[m], placement.y[m]
    dx = np.maximum(xl - x, 0) + np.maximum(x + w[m] - xh, 0)
    dy = np.maximum(yl - y, 0) + np.maximum(y + h[m] - yh, 0)
    dist = dx + dy
    order = np.argsort(-dist, kind="stable")
    return [(str(d.node_names[m[i]]), float(dist[i])) for i in order if dist[i] > 1e-6]


# ----- place -------------------------------------------------------------------------------------
def place_request(ctx: SeedContext) -> dict:
    return {"placer": ctx.placer, "seed": ctx.seed, "device": ctx.device, "placer_params": ctx.cfg.placer_params,
            "timeout": ctx.cfg.timeout}


def run_place(ctx: SeedContext, placement: Placement) -> StageOut:
    from flow.stages.placers import place_cells

    d = ctx.design
    out, params, info = place_cells(d, placement, placer=ctx.placer, seed=ctx.seed, device=ctx.device,
                                    work_dir=ctx.folder / "place", placer_params=dict(ctx.cfg.placer_params),
                                    timeout=ctx.cfg.timeout)
    moved = _moved(out, placement, d.macro_mask | d.fixed)
    if moved.any():
        raise PlacementError(f"placer {ctx.placer!r} moved {int(moved.sum())} fixed macros/pads, e.g. "
                             f"{d.node_names[np.flatnonzero(moved)[0]]!r}")
    info = {"placer": ctx.placer, "placer_reason": ctx.placer_reason, **info}
    return StageOut(out, params, info)


# ----- finalize ----------------------------------------------------------------------------------
REPAIR = "built-in Abacus cell legalizer + one round of detailed placement (flow.placer)"


def _violations(rep) -> dict:
    d = rep.to_dict() if hasattr(rep, "to_dict") else dict(vars(rep))
    if isinstance(d.get("violations"), dict):
        return {k: v for k, v in d["violations"].items() if v}
    return {k: v for k, v in d.items() if k != "legal" and isinstance(v, int | float) and v}


def _repair(ctx: SeedContext, placement: Placement) -> Placement:
    """The built-in Abacus cell legalizer on the std cells (macros and pads stay)."""
    try:
        from flow.placer.legalize import legalize_cells
    except ImportError as exc:
        raise PlacementError(f"placement not legal after `place` and no cell legalizer to repair it ({exc})") from exc
    d = ctx.design
    cells = np.flatnonzero(d.cell_mask & d.movable)
    res = legalize_cells(d, placement, cells)
    out = placement.copy()
    out.x[cells], out.y[cells] = res.x, res.y
    ctx.log.info("finalize: cell legalizer moved cells by %.6g in total", res.displacement_total)
    try:
        from flow.placer.detailed import detailed_place
    except ImportError:
        return out
    out, _ = detailed_place(d, out, cells, rounds=1, seed=ctx.seed)
    return out


def run_finalize(ctx: SeedContext, placement: Placement) -> StageOut:
    d = ctx.design
    pads = _moved(placement, d.placement, d.pad_mask)
    if pads.any():
        raise PlacementError(f"{int(pads.sum())} pads moved, e.g. {d.node_names[np.flatnonzero(pads)[0]]!r}")
    try:
        from flow.metrics import check_legality
    except ImportError:
        warnings.warn("flow.metrics.check_legality not available: legality not checked", stacklevel=2)
        ctx.log.warning("finalize: flow.metrics.check_legality not available, legality NOT checked")
        return StageOut(placement, {}, {"legal": None, "repaired": False})
    rep = check_legality(d, placement)
    if rep.legal:
        return StageOut(placement, {}, {"legal": True, "repaired": False})
    before = _violations(rep)
    ctx.log.warning("finalize: not legal after place (%s); repairing with %s", before, REPAIR)
    fixed = _repair(ctx, placement)
    rep2 = check_legality(d, fixed)
    if not rep2.legal:
        raise PlacementError(f"final placement still not legal after repair: {_violations(rep2)}")
    return StageOut(fixed, {}, {"legal": True, "repaired": True, "violations_before_repair": before})


# ----- evaluate ----------------------------------------------------------------------------------
def _evaluate(design, placement) -> dict:
    try:
        from flow.metrics import evaluate
    except ImportError:
        from flow.metrics import hpwl, macro_hpwl

        logging.getLogger(__name__).warning("flow.metrics.evaluate not available: HPWL only")
        return {"hpwl": hpwl(design, placement), "hpwl_weighted": hpwl(design, placement, weighted=True),
                "macro_hpwl": macro_hpwl(design, placement), "legal": None}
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
        "stage_seconds": dict(ctx.stage_seconds),
        "total_seconds": float(sum(ctx.stage_seconds.values())),
        "versions": ctx.versions(),
        "input_hashes": ctx.input_hashes(),
        "method_info": sample,
        "place_info": place,
        "evaluation": ev,
    }
    if "dreamplace_whpwl" in place:
        metrics["dreamplace_whpwl"] = place["dreamplace_whpwl"]
    if "dreamplace_whpwl" in sample:
        metrics["dreamplace_whpwl_mixed"] = sample["dreamplace_whpwl"]
    if "macros_missed" in sample:
        metrics["macros_missed"] = sample["macros_missed"]
    return StageOut(None, {}, {"hpwl": metrics["hpwl"], "legal": metrics["legal"]}, {"metrics": metrics})


def sample_code(ctx: SeedContext) -> tuple[str, ...]:
    return (type(ctx.method).__module__.split(".")[0] if not type(ctx.method).__module__.startswith("flow.")
            else type(ctx.method).__module__,)


def place_code(ctx: SeedContext) -> tuple[str, ...]:
    return ("flow.dreamplace",) if ctx.placer == "dreamplace" else ("flow.placer",)


def default_stages():
    from flow.stages.context import Stage

    return (
        Stage(1, "sample", "01-sample.pl", run_sample, sample_request, sample_code),
        Stage(2, "legalize", "02-legalize.pl", run_legalize, lambda ctx: {"legalizer": "legalize_macros"},
              lambda ctx: ("flow.macro_legalizer", "flow.macrolegal")),
        Stage(3, "place", "03-place.pl", run_place, place_request, place_code),
        Stage(4, "finalize", "04-final.pl", run_finalize, lambda ctx: {"repair": REPAIR},
              lambda ctx: ("flow.metrics", "flow.placer")),
        Stage(5, "evaluate", "metrics.json", run_evaluate, lambda ctx: {"evaluator": "flow.metrics.evaluate"},
              lambda ctx: ("flow.metrics",)),
    )


def output_path(folder: Path, stage) -> Path:
    return folder / stage.output
