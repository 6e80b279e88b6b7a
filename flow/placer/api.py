"""`place`: global placement, legalization and detailed placement of the std cells (and, in
mixed-size mode, of the movable macros first)."""

from __future__ import annotations

import dataclasses
import io
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from flow.design import Design, Placement
from flow.device import resolve_device
from flow.errors import FlowError, PlacementError
from flow.metrics import hpwl
from flow.placer.detailed import detailed_place
from flow.placer.global_place import global_place
from flow.placer.legalize import ORDERS, legalize_cells
from flow.placer.params import PlacerParams

log = logging.getLogger("flow.placer")


@dataclass
class PlaceResult:
    """The placed design: positions, exact HPWL, legality, seconds per phase, GP iterations."""

    placement: Placement
    hpwl: float
    legal: bool
    times: dict[str, float]
    iterations: int
    params: dict
    gp_overflow: float = 0.0  # where the cells' global placement ended (its last leg)


def pick_device(device: str | None) -> torch.device:
    """The placer's device (:func:`flow.device.resolve_device`), a CUDA one that is absent a PlacementError."""
    try:
        return resolve_device(device)
    except FlowError as exc:
        raise PlacementError(str(exc)) from None


def _check_input(design: Design, p: Placement) -> None:
    n = design.num_nodes
    if len(p.x) != n or len(p.y) != n:
        raise PlacementError(f"placement has {len(p.x)} positions for {n} nodes")
    bad = ~(np.isfinite(p.x) & np.isfinite(p.y))
    if bad.any():
        raise PlacementError(f"node {design.node_names[np.argmax(bad)]!r} has a NaN/inf position")


def place_cells(design: Design, placement: Placement, params: PlacerParams, *, seed: int, device: torch.device,
                logf, progress: bool, times: dict, init: bool = False,
                lam_init: float | None = None) -> tuple[Placement, int, float]:
    """GP + LG + DP of the movable std cells; every other node stays where `placement` has it. With
    `init` the GP starts from the cells' positions in `placement` (at density weight `lam_init`).
    Returns the placement, the GP iterations and the overflow the GP ended at."""
    d = design
    cells_mask = d.cell_mask & d.movable
    out = placement.copy()
    out.orient[cells_mask] = 0
    if not cells_mask.any():
        return out, 0, 0.0
    t = time.perf_counter()
    start = (out.x[cells_mask], out.y[cells_mask]) if init else None
    gp = global_place(d, out, cells_mask, params, seed=seed, device=device, logf=logf, progress=progress,
                      init=start, lam_init=lam_init)
    out.x[gp.mov_idx], out.y[gp.mov_idx] = gp.x, gp.y
    times["global_cells" if init else "global"] = time.perf_counter() - t
    out = finish_cells(d, out, params, seed=seed, logf=logf, progress=progress, times=times)
    return out, gp.iterations, gp.overflow


def mixed_cells_leg(design: Design, placement: Placement, params: PlacerParams, weight: float, *, seed: int,
                    device: torch.device, logf, progress: bool, times: dict) -> tuple[Placement, int, float]:
    """Mixed-size mode's second half: :func:`place_cells` from the cells' spread positions in `placement`
    around its legal macros, at ``mixed_density_weight_factor`` x `weight` (the first leg's, from
    `flow.placer.mixed.place_mixed`; with ``mixed_cells_restart`` the placer's own rule) and with
    ``mixed_macro_halo``."""
    lam = None if params.mixed_cells_restart else weight * params.mixed_density_weight_factor
    cells_leg = dataclasses.replace(params, macro_halo=params.mixed_macro_halo)
    return place_cells(design, placement, cells_leg, seed=seed, device=device, logf=logf, progress=progress,
                       times=times, init=True, lam_init=lam)


def finish_cells(design: Design, placement: Placement, params: PlacerParams, *, seed: int, logf, progress: bool,
                 times: dict) -> Placement:
    """Legalization (Abacus) and detailed placement of the movable std cells from their positions in
    `placement` (after global placement); every other node is an obstacle and stays."""
    d = design
    cells = np.flatnonzero(d.cell_mask & d.movable)
    out = placement.copy()
    if len(cells) == 0:
        return out
    h_gp = hpwl(d, out)
    t = time.perf_counter()
    lg, h_lg, order = legalize_best(d, out, cells, params)
    out.x[cells], out.y[cells] = lg.x, lg.y
    times["legalize"] = time.perf_counter() - t
    if logf:
        logf.write(f"# GP HPWL {h_gp:.6g}; LG HPWL {h_lg:.6g} ({order} order), displacement total "
                   f"{lg.displacement_total:.6g} max {lg.displacement_max:.6g}\n")
    if params.detailed:
        t = time.perf_counter()
        out, _ = detailed_place(d, out, cells, params, seed=seed, logf=logf, progress=progress)
        times["detailed"] = time.perf_counter() - t
    return out


def legalize_best(design: Design, placement: Placement, cells: np.ndarray, params: PlacerParams):
    """(legalization, its HPWL, the order used): one per order `params.lg_order` names ("best": the
    centre and the left-edge order both, the lower HPWL kept)."""
    orders = ORDERS if params.lg_order == "best" else (params.lg_order,)
    best = None
    for order in orders:
        lg = legalize_cells(design, placement, cells, row_search=params.lg_row_search, dy_factor=params.lg_dy_weight,
                            cost=params.lg_cost, order=order, kernels=params.kernels)
        trial = placement.copy()
        trial.x[cells], trial.y[cells] = lg.x, lg.y
        h = hpwl(design, trial)
        if best is None or h < best[1]:
            best = (lg, h, order)
    return best


def place(design: Design, placement: Placement | None = None, *, mixed: bool = False, seed: int = 0,
          device: str | None = None, params: PlacerParams | None = None, log_path: Path | None = None,
          progress: bool = False, warm_weight: float | None = None) -> PlaceResult:
    """Place the std cells (and with `mixed` the movable macros) of `design`.

    Without `mixed`, every macro and fixed node stays exactly where `placement` (default: the
    design's own) has it. With `mixed`, one run places both: cells and movable macros in one global
    placement, the macros legalized by `flow.macrolegal.legalize_macros`, then a second global
    placement leg of the cells alone from their spread positions around the legal macros, and their
    legalization and detailed placement. With `warm_weight` (macros fixed) the cells' global placement
    starts from their positions in `placement` at that density weight, as mixed-size mode's second leg
    (:func:`mixed_cells_leg`): a method that spread the cells around its macros hands them on.
    Raises PlacementError when the cells cannot be legalized.
    """
    from flow.metrics.legality import check_legality

    t_all = time.perf_counter()
    params = params or PlacerParams()
    dev = pick_device(device)
    p0 = (design.placement if placement is None else placement).copy()
    _check_input(design, p0)
    d = design.with_placement(p0)
    times: dict[str, float] = {}
    logf = io.StringIO()
    iterations = 0
    try:
        logf.write(f"# flow placer: design {d.name}, mixed={mixed}, seed={seed}, device={dev}\n")
        if mixed:
            from flow.placer.mixed import place_mixed

            p1, it1, lam = place_mixed(d, p0, params, seed=seed, device=dev, logf=logf, progress=progress,
                                       times=times)
            # the same run goes on: the cells' GP continues from their spread positions around the legal
            # macros (without it, Abacus alone from the first GP's positions: ibm06 9.60e6 vs 5.73e6)
            out, it2, gp_overflow = mixed_cells_leg(d, p1, params, lam, seed=seed, device=dev, logf=logf,
                                                    progress=progress, times=times)
            iterations = it1 + it2
        elif warm_weight is not None:
            logf.write(f"# cells start where the placement has them, density weight {warm_weight:.4g}\n")
            out, iterations, gp_overflow = mixed_cells_leg(d, p0, params, float(warm_weight), seed=seed, device=dev,
                                                           logf=logf, progress=progress, times=times)
        else:
            out, iterations, gp_overflow = place_cells(d, p0, params, seed=seed, device=dev, logf=logf,
                                                       progress=progress, times=times)
        t = time.perf_counter()
        rep = check_legality(d, out)
        times["check"] = time.perf_counter() - t
        h = hpwl(d, out)
        times["total"] = time.perf_counter() - t_all
        logf.write(f"# final HPWL {h:.6g}, legal {rep.legal}, times " +
                   " ".join(f"{k}={v:.2f}s" for k, v in times.items()) + "\n")
        if not rep.legal:
            logf.write(f"# legality violations: {rep.to_dict().get('violations')}\n")
    except Exception as exc:
        logf.write(f"# FAILED: {type(exc).__name__}: {exc}\n")
        raise
    finally:
        if log_path is not None:  # written also when a stage fails
            from flow.bookshelf.text import atomic_write_text

            atomic_write_text(Path(log_path), logf.getvalue())
    log.info("placed %s: HPWL %.6g legal %s in %.1f s", d.name, h, rep.legal, times["total"])
    return PlaceResult(out, h, bool(rep.legal), times, iterations, params.to_dict(), gp_overflow)
