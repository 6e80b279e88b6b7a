"""Std-cell legalization: Abacus (Spindler et al.) into row segments around fixed objects.

Rows are cut into segments by every blocking fixed node; segment ends are snapped to the site
grid. Cells are taken in x order; each goes to the segment (nearest rows first) where the Abacus
cluster collapse raises the row's weighted squared displacement least (the cells it pushes count,
not only its own move; `cost="displacement"` is the cell's own move alone). Cluster positions are
rounded to sites at the end, which keeps the order and cannot create overlaps (widths are whole sites).
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass

import numpy as np

from flow.design import Design, Placement
from flow.errors import FlowError, PlacementError


@dataclass
class Segments:
    """Free row intervals: row index, y, left, right (site-snapped), site width, row height."""

    row: np.ndarray
    y: np.ndarray
    xl: np.ndarray
    xh: np.ndarray
    site: np.ndarray
    height: np.ndarray


def row_segments(design: Design, placement: Placement, blocking: np.ndarray) -> Segments:
    """Cut every row by the nodes of the bool mask `blocking` (at their placed footprints)."""
    r = design.rows
    w, h = design.oriented_size(placement.orient)
    bx0, by0 = placement.x[blocking], placement.y[blocking]
    bx1, by1 = bx0 + w[blocking], by0 + h[blocking]
    keep = (bx1 > bx0) & (by1 > by0)
    bx0, by0, bx1, by1 = bx0[keep], by0[keep], bx1[keep], by1[keep]
    order = np.argsort(bx0, kind="stable")
    bx0, by0, bx1, by1 = bx0[order], by0[order], bx1[order], by1[order]
    rows, ys, xls, xhs, sites, hs = [], [], [], [], [], []
    for i in range(len(r)):
        y0, y1 = r.y[i], r.y[i] + r.height[i]
        sw, x0, x1 = r.site_spacing[i], r.x0[i], r.x1[i]
        hit = (by0 < y1 - 1e-9) & (by1 > y0 + 1e-9) & (bx1 > x0) & (bx0 < x1)
        cur = x0
        for a, b in zip(bx0[hit], bx1[hit], strict=True):
            if a > cur:
                rows.append(i), ys.append(y0), xls.append(cur), xhs.append(a), sites.append(sw), hs.append(r.height[i])
            cur = max(cur, b)
        if cur < x1:
            rows.append(i), ys.append(y0), xls.append(cur), xhs.append(x1), sites.append(sw), hs.append(r.height[i])
    seg = Segments(*(np.asarray(v, dtype=float) for v in (rows, ys, xls, xhs, sites, hs)))
    seg.row = seg.row.astype(np.int64)
    x0r = design.rows.x0[seg.row]
    seg.xl = x0r + np.ceil((seg.xl - x0r) / seg.site - 1e-9) * seg.site
    seg.xh = x0r + np.floor((seg.xh - x0r) / seg.site + 1e-9) * seg.site
    ok = seg.xh - seg.xl >= seg.site - 1e-9
    return Segments(seg.row[ok], seg.y[ok], seg.xl[ok], seg.xh[ok], seg.site[ok], seg.height[ok])


class _Seg:
    """One row segment's Abacus clusters: left x, weight e, q = sum e*(target - offset), width, and
    c = sum e*(target - offset)^2, so a cluster at x costs e x^2 - 2 q x + c (weighted squared x moves)."""

    __slots__ = ("xl", "xh", "used", "cx", "ce", "cq", "cw", "cc", "cells")

    def __init__(self, xl: float, xh: float):
        self.xl, self.xh, self.used = xl, xh, 0.0
        self.cx: list[float] = []
        self.ce: list[float] = []
        self.cq: list[float] = []
        self.cw: list[float] = []
        self.cc: list[float] = []
        self.cells: list[list[int]] = []

    def trial(self, x: float, w: float, ei: float = 1.0) -> tuple[float, float]:
        """(x the cell would get if appended now, the rise of the segment's weighted squared x
        displacement, the cell's own included); no change made."""
        lo, hi = self.xl, self.xh
        e, q, c, cw = ei, ei * x, ei * x * x, w
        before = 0.0
        k = len(self.cx) - 1
        pos = min(max(q / e, lo), hi - cw)
        while k >= 0 and self.cx[k] + self.cw[k] > pos:
            # merge cluster k in front of the trial cluster (whose targets shift by its width)
            ek, qk, wk, xk = self.ce[k], self.cq[k], self.cw[k], self.cx[k]
            before += ek * xk * xk - 2.0 * qk * xk + self.cc[k]
            c = self.cc[k] + c - 2.0 * wk * q + wk * wk * e
            q = qk + q - e * wk
            e += ek
            cw += wk
            pos = min(max(q / e, lo), hi - cw)
            k -= 1
        return pos + cw - w, e * pos * pos - 2.0 * q * pos + c - before

    def add(self, cell: int, x: float, w: float, ei: float = 1.0) -> None:
        lo, hi = self.xl, self.xh
        self.used += w
        self.cx.append(min(max(x, lo), hi - w))
        self.ce.append(ei)
        self.cq.append(ei * x)
        self.cc.append(ei * x * x)
        self.cw.append(w)
        self.cells.append([cell])
        while len(self.cx) > 1 and self.cx[-2] + self.cw[-2] > self.cx[-1]:
            e, q, c, cw, cells = self.ce.pop(), self.cq.pop(), self.cc.pop(), self.cw.pop(), self.cells.pop()
            self.cx.pop()
            wk = self.cw[-1]
            self.cc[-1] += c - 2.0 * wk * q + wk * wk * e
            self.cq[-1] += q - e * wk
            self.ce[-1] += e
            self.cw[-1] += cw
            self.cells[-1].extend(cells)
            self.cx[-1] = min(max(self.cq[-1] / self.ce[-1], lo), hi - self.cw[-1])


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
    "displacement": the cell's own |dx| + dy_factor*|dy| (weight 1). `kernels` as PlacerParams.kernels:
    "numba" (auto: from AUTO_NUMBA_DP_CELLS cells) runs the loop compiled (flow.placer.abacus), with
    the same positions."""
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
    if _use_kernel(kernels, len(cells)):
        x, y = _assign_compiled(d, seg, cells, take, x0, y0, wc, ew, row_search=row_search, dy_factor=dy_factor,
                                quadratic=cost == "quadratic")
    else:
        segs = _assign(d, seg, cells, take, x0, y0, wc, ew, row_search=row_search, dy_factor=dy_factor,
                       quadratic=cost == "quadratic")
        x, y = _positions(segs, seg, wc)
    disp = np.abs(x - x0) + np.abs(y - y0)
    return LegalizeResult(x, y, float(disp.sum()), float(disp.max(initial=0.0)), time.perf_counter() - t0)


def _use_kernel(kernels: str, n_cells: int) -> bool:
    from flow.placer.wirelength import AUTO_NUMBA_DP_CELLS, check_kernel

    return check_kernel(kernels, "cpu", n_cells, AUTO_NUMBA_DP_CELLS) == "numba"


def _assign_compiled(d: Design, seg: Segments, cells: np.ndarray, order: np.ndarray, x0, y0, wc, ew, *,
                     row_search: int, dy_factor: float, quadratic: bool) -> tuple[np.ndarray, np.ndarray]:
    """`_assign` and `_positions` by flow.placer.abacus (the same positions)."""
    from flow.placer.abacus import abacus

    by_xl = np.argsort(seg.xl, kind="stable")
    row_seg = by_xl[np.argsort(seg.row[by_xl], kind="stable")].astype(np.int64)
    row_ptr = np.concatenate([[0], np.cumsum(np.bincount(seg.row, minlength=len(d.rows)))]).astype(np.int64)
    row_of_y = np.argsort(d.rows.y).astype(np.int64)
    x = np.empty(len(cells))
    y = np.empty(len(cells))
    f = float
    bad = abacus(order.astype(np.int64), x0, y0, wc.astype(f), ew.astype(f), seg.xl.astype(f), seg.xh.astype(f),
                 seg.y.astype(f), seg.site.astype(f), row_ptr, row_seg, seg.xl[row_seg].astype(f),
                 d.rows.y[row_of_y].astype(f), row_of_y, int(row_search), float(dy_factor), bool(quadratic), x, y)
    if bad >= 0:
        raise PlacementError(f"cell {d.node_names[cells[bad]]!r} (width {wc[bad]:g}) fits in no row segment: "
                             "the free row space near it is full")
    return x, y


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


def _assign(d: Design, seg: Segments, cells: np.ndarray, order: np.ndarray, x0, y0, wc, ew, *, row_search: int,
            dy_factor: float, quadratic: bool) -> list[_Seg]:
    """Append every cell (in `order`) to its cheapest segment, rows scanned outward from its own."""
    nrows = len(d.rows)
    by_row: list[list[int]] = [[] for _ in range(nrows)]
    for k in np.argsort(seg.xl, kind="stable"):
        by_row[int(seg.row[k])].append(int(k))
    row_left = [[float(seg.xl[k]) for k in ks] for ks in by_row]
    segs = [_Seg(float(a), float(b)) for a, b in zip(seg.xl, seg.xh, strict=True)]
    row_of_y = np.argsort(d.rows.y)
    # plain Python scalars in the per-cell loop (numpy scalar indexing costs a microsecond each)
    ys_l, row_of_y_l = d.rows.y[row_of_y].tolist(), row_of_y.tolist()
    x0_l, y0_l, wc_l, ew_l = x0.tolist(), y0.tolist(), wc.tolist(), ew.tolist()
    inf = math.inf
    for ci in order.tolist():
        xc, yc, wi, ei = x0_l[ci], y0_l[ci], wc_l[ci], ew_l[ci]
        best, best_cost = -1, inf
        r0 = min(max(bisect.bisect_left(ys_l, yc), 0), nrows - 1)
        lo_i, hi_i = r0 - 1, r0
        tried = 0
        while lo_i >= 0 or hi_i < nrows:
            dlo = abs(ys_l[lo_i] - yc) if lo_i >= 0 else inf
            dhi = abs(ys_l[hi_i] - yc) if hi_i < nrows else inf
            if dlo <= dhi:
                ri, dy = row_of_y_l[lo_i], dlo * dy_factor
                lo_i -= 1
            else:
                ri, dy = row_of_y_l[hi_i], dhi * dy_factor
                hi_i += 1
            if quadratic:
                dy = ei * dy * dy
            if dy >= best_cost or (tried >= 2 * row_search and best >= 0):
                break
            tried += 1
            ks = by_row[ri]
            j = bisect.bisect_right(row_left[ri], xc) - 1
            for jj in (j, j + 1, j - 1, j + 2, j - 2):
                if jj < 0 or jj >= len(ks):
                    continue
                s = segs[ks[jj]]
                if s.used + wi > s.xh - s.xl + 1e-9:
                    continue
                gap = max(s.xl - xc, xc + wi - s.xh, 0.0)
                if (ei * gap * gap if quadratic else gap) + dy >= best_cost:  # a lower bound of its cost
                    continue
                pos, rise = s.trial(xc, wi, ei)
                c = (rise if quadratic else abs(pos - xc)) + dy
                if c < best_cost:
                    best, best_cost = ks[jj], c
        if best < 0:
            raise PlacementError(f"cell {d.node_names[cells[ci]]!r} (width {wi:g}) fits in no row segment: "
                                 "the free row space near it is full")
        segs[best].add(ci, xc, wi, ei)
    return segs


def _positions(segs: list[_Seg], seg: Segments, wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cluster positions rounded to sites, members side by side."""
    x = np.empty(len(wc))
    y = np.empty(len(wc))
    for k, s in enumerate(segs):
        st = seg.site[k]
        for cx, cw, members in zip(s.cx, s.cw, s.cells, strict=True):
            px = s.xl + round((cx - s.xl) / st) * st
            px = min(max(px, s.xl), s.xh - cw)
            ws = wc[members]
            x[members] = px + np.concatenate([[0.0], np.cumsum(ws)[:-1]])
            y[members] = seg.y[k]
    return x, y
