"""Std-cell legalization: Abacus (Spindler et al.) into row segments around fixed objects.

Rows are cut into segments by every blocking fixed node; segment ends are snapped to the site
grid. Cells are taken in x order; each goes to the segment (nearest rows first) where the Abacus
cluster collapse raises the row's weighted squared displacement least (the cells it pushes count,
not only its own move; `cost="displacement"` is the cell's own move alone). Cluster positions are
rounded to sites at the end, which keeps the order and cannot create overlaps (widths are whole sites).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from flow.design import Design, Placement
from flow.errors import FlowError, PlacementError
from flow.placer.ops.backend import cell_ops, pick_backend
from flow.placer.ops.segments import Segments, row_segments


@dataclass
class LegalizeResult:
    x: np.ndarray
    y: np.ndarray
    displacement_total: float
    displacement_max: float
    seconds: float


COSTS = ("quadratic", "displacement")
ORDERS = ("center", "left")


def legalize_cells(design: Design, placement: Placement, cells: np.ndarray, *, row_search: int = 40,
                   weights: np.ndarray | None = None, dy_factor: float = 1.0, cost: str = "quadratic",
                   order: str = "center", kernels: str = "auto") -> LegalizeResult:
    """Legal lower-left positions for the node indices `cells` (std cells at `placement`); every
    other node that blocks (not terminal_NI, positive area) is an obstacle.

    Cells are taken in `order` of their x (centre or left edge). `cost` picks each one's segment:
    "quadratic": the rise of the row's weighted squared displacement, the cells its cluster pushes
    included, plus e*(dy_factor*dy)^2 (weight e: `weights`, default the width in sites);
    "displacement": the cell's own |dx| + dy_factor*|dy| (weight 1). `kernels` as PlacerParams.kernels
    picks the row search's backend (flow.placer.ops.abacus: numba, auto from AUTO_NUMBA_DP_CELLS cells, or
    the Python loop; the same positions)."""
    if cost not in COSTS or order not in ORDERS:
        raise FlowError(f"placer lg_cost {cost!r} / lg_order {order!r}: expected one of {COSTS} / {ORDERS}")
    t0 = time.perf_counter()
    d = design
    is_cell = np.zeros(d.num_nodes, bool)
    is_cell[cells] = True
    w_all, h_all = d.oriented_size(placement.orient)
    seg = row_segments(d, placement, ~is_cell & ~d.terminal_ni & (w_all * h_all > 0))
    if len(seg.row) == 0 and len(cells):
        raise PlacementError("no free row segment: the rows are entirely covered by fixed objects")
    x0, y0 = placement.x[cells].astype(float), placement.y[cells].astype(float)
    if not (np.isfinite(x0).all() and np.isfinite(y0).all()):
        raise PlacementError("cell positions contain NaN/inf before legalization")
    site = float(np.median(seg.site)) if len(seg.site) else 1.0
    wc = np.ceil(d.width[cells] / site - 1e-9) * site
    _check_fits(d, cells, wc, seg)
    if weights is not None:
        ew = np.asarray(weights, float)
    else:
        ew = wc / site if cost == "quadratic" else np.ones(len(cells))
    key = x0 + 0.5 * wc if order == "center" else x0
    take = np.argsort(key, kind="stable")
    ops = cell_ops(pick_backend(kernels, len(cells), stage="cells"))
    x, y, bad = ops.abacus(d, seg, take, x0, y0, wc, ew, row_search=row_search, dy_factor=dy_factor,
                           quadratic=cost == "quadratic")
    if bad >= 0:
        raise PlacementError(f"cell {d.node_names[cells[bad]]!r} (width {wc[bad]:g}) fits in no row segment: "
                             "the free row space near it is full")
    disp = np.abs(x - x0) + np.abs(y - y0)
    return LegalizeResult(x, y, float(disp.sum()), float(disp.max(initial=0.0)), time.perf_counter() - t0)


def _check_fits(d: Design, cells: np.ndarray, wc: np.ndarray, seg: Segments) -> None:
    hc = d.height[cells]
    rh = float(np.max(seg.height)) if len(seg.height) else 0.0
    if (hc > rh + 1e-9).any():
        bad = cells[np.argmax(hc > rh + 1e-9)]
        raise PlacementError(f"cell {d.node_names[bad]!r} is {d.height[bad]:g} tall, taller than a row "
                             f"({rh:g}): multi-row cells are not supported by the cell legalizer")
    cap = float((seg.xh - seg.xl).sum())
    if wc.sum() > cap + 1e-6:
        raise PlacementError(f"total cell width {wc.sum():.6g} exceeds the free row length {cap:.6g}")
