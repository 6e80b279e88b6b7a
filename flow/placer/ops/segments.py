"""Row segments: the rows cut by every blocking fixed node, their ends snapped to the site grid; the free
space the cell legalizer (`flow.placer.legalize`) fills and detailed placement (`flow.placer.detailed`)
keeps cells in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flow.design import Design, Placement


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
