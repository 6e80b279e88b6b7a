"""Exact legality check of a placement, vectorised (sort-and-sweep; no Python loop per node).

`legal` holds only when every one of these holds (absolute tolerance ``TOL`` on every comparison):

- std cells sit on rows and sites: y equals a row's y, ``x - x0`` is a multiple of the row's site spacing,
  and the cell lies within the (sub)row's extent (abutting subrows of one y are merged);
- movable objects lie inside the core box;
- no two objects inside the core overlap: cell-cell, cell-macro and macro-macro, where "macro" includes
  every fixed in-core object (``terminal_NI`` objects and pads never block);
- fixed objects are where the design has them (positions compared to ``design.placement``).

Overlaps between two FIXED objects are a property of the design, not of the placement: they are
reported (``fixed_fixed_overlaps``) but do not make the placement illegal.
Displacement against a reference placement is Manhattan (|dx| + |dy|) of the lower-left corners.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from flow.design import CELL, MACRO, Design, Placement
from flow.errors import PlacementError

TOL = 1e-6
MAX_EXAMPLES = 20
PAIR_BUDGET = 4_000_000  # candidate pairs examined per sweep before giving up (report is then a lower bound)


@dataclass
class LegalityReport:
    """Counts and areas of each violation type; ``legal`` is true only when all counts are zero."""

    legal: bool
    cells_off_row: int = 0  # y not a row's y, or outside every subrow at that y
    cells_off_site: int = 0  # on a row but x not on its site grid
    outside_core: int = 0  # movable objects not wholly inside the core
    outside_core_area: float = 0.0
    cell_cell_overlaps: int = 0  # overlapping pairs
    cell_cell_overlap_area: float = 0.0
    cell_macro_overlaps: int = 0
    cell_macro_overlap_area: float = 0.0
    macro_macro_overlaps: int = 0  # at least one of the two movable
    macro_macro_overlap_area: float = 0.0
    fixed_moved: int = 0  # fixed nodes not at the design's position
    fixed_moved_max: float = 0.0
    macros_off_grid: int = 0  # informational: movable macros not on a row's y and its site grid
    fixed_fixed_overlaps: int = 0  # informational (a design property)
    fixed_fixed_overlap_area: float = 0.0
    overlap_truncated: bool = False  # too many overlaps to list: overlap counts/areas are lower bounds
    displacement_total: float | None = None  # movable nodes vs the reference (Manhattan)
    displacement_max: float | None = None
    macro_displacement_total: float | None = None
    macro_displacement_max: float | None = None
    seconds: float = 0.0
    examples: dict[str, list] = field(default_factory=dict)  # offending names per type ([a, b, area] for pairs)

    @property
    def macro_overlap_area(self) -> float:
        return self.macro_macro_overlap_area

    def found(self) -> dict[str, int]:
        """The violation types that occur, with their counts (empty when legal, truncation aside)."""
        return {k: v for k, v in self.violations().items() if v}

    def violations(self) -> dict[str, int]:
        """Count of each violation type that decides legality."""
        return {
            "cells_off_row": self.cells_off_row,
            "cells_off_site": self.cells_off_site,
            "outside_core": self.outside_core,
            "cell_cell_overlaps": self.cell_cell_overlaps,
            "cell_macro_overlaps": self.cell_macro_overlaps,
            "macro_macro_overlaps": self.macro_macro_overlaps,
            "fixed_moved": self.fixed_moved,
        }

    def to_dict(self) -> dict:
        d = asdict(self)
        d["macro_overlap_area"] = self.macro_overlap_area
        d["violations"] = self.violations()
        return d


# ----- input validation --------------------------------------------------------------------------
def validate_placement(design: Design, placement: Placement, what: str = "placement") -> None:
    """Raise PlacementError on a length mismatch or a non-finite position (naming the node)."""
    n = design.num_nodes
    for name in ("x", "y", "orient"):
        if len(getattr(placement, name)) != n:
            raise PlacementError(f"{what}: {name} has {len(getattr(placement, name))} entries, design has {n} nodes")
    bad = ~(np.isfinite(placement.x) & np.isfinite(placement.y))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise PlacementError(
            f"{what}: node {design.node_names[i]!r} has a non-finite position "
            f"({placement.x[i]}, {placement.y[i]}); {int(bad.sum())} node(s) affected"
        )


# ----- sweeps --------------------------------------------------------------------------------------
def _group_prefix_max(group: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Running maximum of `values` restarting at each new group (groups sorted ascending), exact."""
    if len(values) == 0:
        return values.copy()
    uniq = np.unique(values)
    r = np.searchsorted(uniq, values).astype(np.int64)
    m = np.int64(len(uniq))
    key = group.astype(np.int64) * m + r
    return uniq[np.maximum.accumulate(key) - group.astype(np.int64) * m]


def _self_pairs(group: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Pairs (a, b) of items of the same group whose [lo, hi) intervals overlap by more than TOL."""
    n = len(lo)
    empty = np.zeros(0, np.int64)
    if n < 2:
        return empty, empty, False
    order = np.lexsort((lo, group))
    g, lo_s, hi_s = group[order], lo[order], hi[order]
    pm = _group_prefix_max(g, hi_s)
    out_a, out_b = [], []
    active = np.arange(1, n)
    spent, k, truncated = 0, 1, False
    while len(active):
        j = active - k
        ok = j >= 0
        active, j = active[ok], j[ok]
        ok = (g[j] == g[active]) & (pm[j] > lo_s[active] + TOL)
        active, j = active[ok], j[ok]
        hit = hi_s[j] > lo_s[active] + TOL
        out_a.append(order[j[hit]])
        out_b.append(order[active[hit]])
        spent += len(active)
        if spent > PAIR_BUDGET:
            truncated = bool(len(active))
            break
        k += 1
    return np.concatenate(out_a or [empty]), np.concatenate(out_b or [empty]), truncated


def _cross_pairs(
    q_group: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray, t_group: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Pairs (query, target) of the same group whose intervals overlap by more than TOL."""
    empty = np.zeros(0, np.int64)
    if len(q_lo) == 0 or len(t_lo) == 0:
        return empty, empty, False
    order = np.lexsort((t_lo, t_group))
    tg, tl, th = t_group[order].astype(np.int64), t_lo[order], t_hi[order]
    pm = _group_prefix_max(tg, th)
    uniq = np.unique(tl)
    m = np.int64(len(uniq) + 1)
    tkey = tg * m + np.searchsorted(uniq, tl)
    qg = q_group.astype(np.int64)
    qkey = qg * m + np.searchsorted(uniq, q_hi - TOL, side="left")
    j = np.searchsorted(tkey, qkey, side="left") - 1  # last target with lo < q_hi - TOL in the group
    q = np.arange(len(q_lo))
    out_q, out_t = [], []
    spent, truncated = 0, False
    while len(q):
        ok = j >= 0
        q, j = q[ok], j[ok]
        ok = (tg[j] == qg[q]) & (pm[j] > q_lo[q] + TOL)
        q, j = q[ok], j[ok]
        hit = th[j] > q_lo[q] + TOL
        out_q.append(q[hit])
        out_t.append(order[j[hit]])
        spent += len(q)
        if spent > PAIR_BUDGET:
            truncated = bool(len(q))
            break
        j = j - 1
    return np.concatenate(out_q or [empty]), np.concatenate(out_t or [empty]), truncated


def _expand_rows(
    y: np.ndarray, h: np.ndarray, yl: float, yh: float, row_h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(item, bucket, first bucket of item) for every row-height bucket each object's y-range touches.

    y is clipped to a band around the core first: far-away objects then share buckets (more candidates,
    each checked on the true rectangles) instead of producing huge bucket numbers.
    """
    span = (yh - yl) + row_h
    y = np.clip(y, yl - span, yh + span)
    h = np.minimum(h, 3 * span)
    b_lo = np.floor((y - yl + TOL) / row_h).astype(np.int64)
    b_hi = np.maximum(np.ceil((y + h - yl - TOL) / row_h).astype(np.int64) - 1, b_lo)
    count = b_hi - b_lo + 1
    item = np.repeat(np.arange(len(y)), count)
    start = np.cumsum(count) - count
    bucket = b_lo[item] + (np.arange(len(item)) - start[item])
    return item, bucket, b_lo


def _rect_overlap(x, y, w, h, a, b) -> np.ndarray:
    """Intersection area of rectangles a[i] and b[i] (0 when they only touch)."""
    ox = np.minimum(x[a] + w[a], x[b] + w[b]) - np.maximum(x[a], x[b])
    oy = np.minimum(y[a] + h[a], y[b] + h[b]) - np.maximum(y[a], y[b])
    return np.where((ox > TOL) & (oy > TOL), np.maximum(ox, 0) * np.maximum(oy, 0), 0.0)


# ----- rows ------------------------------------------------------------------------------------------
def _row_segments(design: Design) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows sorted by (y, x0) with abutting subrows of equal y and spacing merged: (y, x0, x1, spacing)."""
    r = design.rows
    order = np.lexsort((r.x0, r.y))
    y, x0, x1, sp = r.y[order], r.x0[order], r.x1[order], r.site_spacing[order]
    if len(y) == 0:
        return y, x0, x1, sp
    new = np.ones(len(y), bool)
    new[1:] = (np.abs(y[1:] - y[:-1]) > TOL) | (np.abs(x0[1:] - x1[:-1]) > TOL) | (sp[1:] != sp[:-1])
    first = np.flatnonzero(new)
    seg_x1 = np.maximum.reduceat(x1, first)
    return y[first], x0[first], seg_x1, sp[first]


def _on_rows(design: Design, x, y, w) -> tuple[np.ndarray, np.ndarray]:
    """(on_row, on_site) for objects at (x, y) of width w: a row of equal y whose extent holds them."""
    sy, sx0, sx1, ssp = _row_segments(design)
    n = len(x)
    if len(sy) == 0:
        return np.zeros(n, bool), np.zeros(n, bool)
    ys = np.unique(sy)
    seg_g = np.searchsorted(ys, sy)
    iy = np.clip(np.searchsorted(ys, y - TOL), 0, len(ys) - 1)
    y_ok = np.abs(ys[iy] - y) <= TOL
    ux = np.unique(sx0)
    m = np.int64(len(ux) + 1)
    skey = seg_g * m + np.searchsorted(ux, sx0)
    qkey = iy * m + np.searchsorted(ux, x + TOL, side="right")
    s = np.searchsorted(skey, qkey, side="left") - 1  # last segment of that y starting at or before x
    s_ok = s >= 0
    s = np.maximum(s, 0)
    on_row = y_ok & s_ok & (seg_g[s] == iy) & (x + w <= sx1[s] + TOL)
    ratio = (x - sx0[s]) / ssp[s]
    on_site = on_row & (np.abs(ratio - np.round(ratio)) * ssp[s] <= TOL)
    return on_row, on_site


# ----- the check -------------------------------------------------------------------------------------
def check_legality(
    design: Design, placement: Placement | None = None, reference: Placement | None = None
) -> LegalityReport:
    """Check `placement` (default: the design's own) against the design's rows, core and fixed objects."""
    t0 = time.perf_counter()
    d = design
    p = d.placement if placement is None else placement
    validate_placement(d, p)
    if reference is not None:
        validate_placement(d, reference, "reference")
    names = d.node_names
    x, y = np.asarray(p.x, float), np.asarray(p.y, float)
    w, h = d.oriented_size(p.orient)
    kind = d.kind
    fixed = d.fixed
    movable = ~fixed
    rep = LegalityReport(legal=True)
    ex = rep.examples

    def note(key: str, idx: np.ndarray) -> None:
        if len(idx):
            ex[key] = [str(names[i]) for i in idx[:MAX_EXAMPLES]]

    def pairs(key: str, a: np.ndarray, b: np.ndarray, ov: np.ndarray) -> None:
        if len(a):
            top = np.argpartition(-ov, MAX_EXAMPLES)[:MAX_EXAMPLES] if len(ov) > MAX_EXAMPLES else np.arange(len(ov))
            top = top[np.argsort(-ov[top], kind="stable")]  # the largest overlaps first
            ex[key] = [[str(names[a[i]]), str(names[b[i]]), float(ov[i])] for i in top]

    # fixed objects where the design has them
    d0 = d.placement
    dev = np.abs(x - d0.x) + np.abs(y - d0.y)
    moved = fixed & (dev > TOL)
    rep.fixed_moved = int(moved.sum())
    rep.fixed_moved_max = float(dev[fixed].max()) if fixed.any() else 0.0
    note("fixed_moved", np.flatnonzero(moved))

    # movable objects inside the core
    xl, yl, xh, yh = d.core
    out = movable & ((x < xl - TOL) | (y < yl - TOL) | (x + w > xh + TOL) | (y + h > yh + TOL))
    rep.outside_core = int(out.sum())
    if rep.outside_core:
        iw = np.clip(np.minimum(x + w, xh) - np.maximum(x, xl), 0, None)
        ih = np.clip(np.minimum(y + h, yh) - np.maximum(y, yl), 0, None)
        rep.outside_core_area = float((w * h - iw * ih)[out].sum())
    note("outside_core", np.flatnonzero(out))

    # std cells on rows and sites
    cells = np.flatnonzero((kind == CELL) & movable)
    on_row, on_site = _on_rows(d, x[cells], y[cells], w[cells])
    rep.cells_off_row = int((~on_row).sum())
    rep.cells_off_site = int((on_row & ~on_site).sum())
    note("cells_off_row", cells[~on_row])
    note("cells_off_site", cells[on_row & ~on_site])

    mac = np.flatnonzero((kind == MACRO) & movable)
    m_row, m_site = _on_rows(d, x[mac], y[mac], w[mac])
    rep.macros_off_grid = int((~m_site).sum())
    note("macros_off_grid", mac[~m_site])

    # overlaps: cells are row-bucketed; macros = every blocking non-cell object in the core
    area = w * h
    blocking = ~d.terminal_ni & (area > 0)
    macros = np.flatnonzero((kind == MACRO) & blocking)
    cells = cells[blocking[cells]]
    row_h = d.rows.row_height if len(d.rows) else 1.0
    truncated = False

    ci, cb, cblo = _expand_rows(y[cells], h[cells], yl, yh, row_h)
    a, b, tr = _self_pairs(cb, x[cells][ci], (x + w)[cells][ci])
    truncated |= tr
    keep = cb[a] == np.maximum(cblo[ci[a]], cblo[ci[b]])  # count each pair once, in its first common row
    a, b = cells[ci[a[keep]]], cells[ci[b[keep]]]
    ov = _rect_overlap(x, y, w, h, a, b)
    hit = ov > 0
    rep.cell_cell_overlaps = int(hit.sum())
    rep.cell_cell_overlap_area = float(ov.sum())
    pairs("cell_cell_overlaps", a[hit], b[hit], ov[hit])

    mi, mb, mblo = _expand_rows(y[macros], h[macros], yl, yh, row_h)
    qa, tb, tr = _cross_pairs(cb, x[cells][ci], (x + w)[cells][ci], mb, x[macros][mi], (x + w)[macros][mi])
    truncated |= tr
    keep = cb[qa] == np.maximum(cblo[ci[qa]], mblo[mi[tb]])
    a, b = cells[ci[qa[keep]]], macros[mi[tb[keep]]]
    ov = _rect_overlap(x, y, w, h, a, b)
    hit = ov > 0
    rep.cell_macro_overlaps = int(hit.sum())
    rep.cell_macro_overlap_area = float(ov.sum())
    pairs("cell_macro_overlaps", a[hit], b[hit], ov[hit])

    a, b, tr = _self_pairs(np.zeros(len(macros), np.int64), x[macros], (x + w)[macros])
    truncated |= tr
    a, b = macros[a], macros[b]
    ov = _rect_overlap(x, y, w, h, a, b)
    hit = ov > 0
    both_fixed = fixed[a] & fixed[b]
    mm = hit & ~both_fixed
    rep.macro_macro_overlaps = int(mm.sum())
    rep.macro_macro_overlap_area = float(ov[mm].sum())
    rep.fixed_fixed_overlaps = int((hit & both_fixed).sum())
    rep.fixed_fixed_overlap_area = float(ov[hit & both_fixed].sum())
    pairs("macro_macro_overlaps", a[mm], b[mm], ov[mm])
    rep.overlap_truncated = bool(truncated)

    # displacement against a reference
    if reference is not None:
        disp = np.abs(x - reference.x) + np.abs(y - reference.y)
        mv = disp[movable]
        mc = disp[movable & (kind == MACRO)]
        rep.displacement_total = float(mv.sum())
        rep.displacement_max = float(mv.max()) if len(mv) else 0.0
        rep.macro_displacement_total = float(mc.sum())
        rep.macro_displacement_max = float(mc.max()) if len(mc) else 0.0

    rep.legal = not any(rep.violations().values()) and not truncated
    rep.seconds = time.perf_counter() - t0
    return rep
