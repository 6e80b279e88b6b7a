"""What the finalize stage repairs in an illegal placement, and how (the flow's own cell legalizer, then
detailed placement of the cells it moved).

Repaired (cell-level; the placer's macros and every fixed object stay exactly where they are):
  `cells_off_row`, `cells_off_site`, `cell_cell_overlaps`, `cell_macro_overlaps`, and `outside_core` when
  only std cells lie outside the core.
Repaired only where the placer itself placed the macros (a mixed-size method, whose placement is the
result): `macro_macro_overlaps` and movable macros outside the core, by the flow's macro legalizer
(minimal displacement, fixed objects stay) before the cells.
Not repaired, the seed fails (otherwise the macro positions are the method's answer, already legalized by
the flow; fixed objects are the design's): `fixed_moved` (a fixed macro or pad moved), macro overlaps or a
macro outside the core, and any cell-level illegality the legalizer cannot resolve (no room left in rows).
"""

from __future__ import annotations

import numpy as np

from flow.design import Design, Placement
from flow.errors import PlacementError
from flow.metrics import hpwl

REPAIR = "built-in Abacus cell legalizer, then one round of detailed placement of the cells it moved (flow.placer)"
MACRO_REPAIR = "the flow's macro legalizer (flow.macrolegal, minimal displacement), then " + REPAIR
REPAIRABLE = ("cells_off_row", "cells_off_site", "cell_cell_overlaps", "cell_macro_overlaps", "outside_core")
MACRO_REPAIRABLE = ("macro_macro_overlaps", "macros_outside_core")
TOL = 1e-6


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
    return [(str(d.node_names[m[i]]), float(dist[i])) for i in order if dist[i] > TOL]


def unrepairable(design: Design, placement: Placement, found: dict, macros: bool = False) -> dict:
    """The violations the finalize stage does not repair (empty: it may try); `macros`: the placer placed
    the macros, so their overlaps and a macro outside the core are repairable too."""
    bad = {k: v for k, v in found.items() if k not in REPAIRABLE}
    if found.get("outside_core"):
        n = len(outside_core(design, placement))
        if n:
            bad["macros_outside_core"] = n
    if macros:
        bad = {k: v for k, v in bad.items() if k not in MACRO_REPAIRABLE}
    return bad


def macro_violations(found: dict, design: Design, placement: Placement) -> bool:
    """Whether the macros themselves need the macro legalizer (overlapping, or outside the core)."""
    return bool(found.get("macro_macro_overlaps")) or bool(outside_core(design, placement))


def repair_macros(design: Design, placement: Placement) -> tuple[Placement, dict]:
    """The movable macros legalized by the flow's macro legalizer; (placement, what moved)."""
    from flow.macrolegal import legalize_macros

    res = legalize_macros(design, placement)
    return res.placement, {"macros_moved": res.moved, "macro_displacement_total": res.displacement_total,
                           "macro_displacement_max": res.displacement_max}


def _moved_stats(before: Placement, after: Placement, nodes: np.ndarray) -> dict:
    """How many of `nodes` moved between two placements and by how much (Manhattan, lower-left)."""
    disp = np.abs(after.x[nodes] - before.x[nodes]) + np.abs(after.y[nodes] - before.y[nodes])
    moved = disp > TOL
    return {"cells_moved": int(moved.sum()), "displacement_total": float(disp.sum()),
            "displacement_max": float(disp.max(initial=0.0))}


def repair_cells(design: Design, placement: Placement, seed: int) -> tuple[Placement, dict]:
    """Legalize the std cells (macros and fixed objects are obstacles and stay), then one round of
    detailed placement of the cells the legalizer moved; (placement, report of what moved)."""
    from flow.placer.detailed import detailed_place
    from flow.placer.legalize import legalize_cells

    d = design
    cells = np.flatnonzero(d.cell_mask & d.movable)
    lg = legalize_cells(d, placement, cells)
    legal = placement.copy()
    legal.x[cells], legal.y[cells] = lg.x, lg.y
    moved = cells[(np.abs(legal.x[cells] - placement.x[cells]) + np.abs(legal.y[cells] - placement.y[cells])) > TOL]
    out = legal
    if len(moved):
        out, _ = detailed_place(d, legal, moved, rounds=1, seed=seed)
    report = {
        "method": REPAIR,
        "legalizer": _moved_stats(placement, legal, cells),
        "detailed": _moved_stats(legal, out, moved),
        **_moved_stats(placement, out, cells),
        "macros_moved": 0,
        "hpwl_before": float(hpwl(d, placement)),
        "hpwl_after": float(hpwl(d, out)),
    }
    return out, report


def repair(design: Design, placement: Placement, found: dict, seed: int, evidence: str = "",
           macros: bool = False) -> tuple[Placement, dict]:
    """Repair `placement` whose violations are `found`, or raise PlacementError naming why it cannot be
    (with `evidence`, e.g. the placer's own log line, appended). `macros`: the placer placed the macros (a
    mixed-size method), so overlapping macros are legalized first."""
    why = f"; {evidence}" if evidence else ""
    bad = unrepairable(design, placement, found, macros)
    if bad:
        raise PlacementError(f"final placement not legal and not repairable by the flow ({bad}; all: {found}): "
                             f"the flow does not move a method's macros or a fixed object{why}")
    try:
        if not (macros and macro_violations(found, design, placement)):
            return repair_cells(design, placement, seed)
        start, moved = repair_macros(design, placement)
        out, report = repair_cells(design, start, seed)
        report.update(moved, method=MACRO_REPAIR, hpwl_before=float(hpwl(design, placement)))
        return out, report
    except PlacementError as exc:
        raise PlacementError(f"final placement not legal ({found}) and the cell legalizer cannot repair it: "
                             f"{exc}{why}") from exc
