"""Greedy fallback: put a macro on the nearest free grid spot among already placed rectangles.

Candidate coordinates are the target, the core edges and the grid positions touching an edge of a
placed rectangle (any free spot slides left then down onto such a pair), so an exhausted search
proves there is no free spot for this macro given the others.
"""

from __future__ import annotations

import numpy as np

from flow.macrolegal.geometry import EPS, Grid, overlaps_any


def _candidates(t: float, lo_edges: np.ndarray, hi_edges: np.ndarray, size: float, to_i, top: float) -> np.ndarray:
    c = np.concatenate([[t, 0.0, top], np.ceil(to_i(hi_edges) - EPS), np.floor(to_i(lo_edges - size) + EPS)])
    c = np.unique(np.clip(c, 0.0, top))
    return c[np.argsort(np.abs(c - t), kind="stable")]


def nearest_free(
    g: Grid,
    w: float,
    h: float,
    tix: float,
    tiy: float,
    rx: np.ndarray,
    ry: np.ndarray,
    rw: np.ndarray,
    rh: np.ndarray,
    chunk: int = 1024,
) -> tuple[float, float] | None:
    """Grid indices (ix, iy) of the free spot closest (L1, approximately) to (tix, tiy); None if none."""
    top_x, top_y = float(g.max_ix(w)), float(g.max_iy(h))
    if top_x < 0 or top_y < 0:
        return None
    tix, tiy = float(np.clip(tix, 0, top_x)), float(np.clip(tiy, 0, top_y))
    cx = _candidates(tix, rx, rx + rw, w, g.to_ix, top_x)
    cy = _candidates(tiy, ry, ry + rh, h, g.to_iy, top_y)
    kx, ky = min(len(cx), 64), min(len(cy), 64)
    done_x = done_y = 0
    while True:
        # pairs not yet checked: the new x's with all y's so far, and the old x's with the new y's
        xs, ys = cx[:kx], cy[:ky]
        gx, gy = np.meshgrid(np.arange(kx), np.arange(ky), indexing="ij")
        new = (gx >= done_x) | (gy >= done_y)
        ax, ay = xs[gx[new]], ys[gy[new]]
        cost = np.abs(ax - tix) * g.sx + np.abs(ay - tiy) * g.sy
        order = np.argsort(cost, kind="stable")
        ax, ay = ax[order], ay[order]
        qx_all, qy_all = g.from_ix(ax), g.from_iy(ay)
        for lo in range(0, len(ax), chunk):
            qx, qy = qx_all[lo : lo + chunk], qy_all[lo : lo + chunk]
            # only rectangles that reach the chunk's bounding box matter
            near = (rx < qx.max() + w) & (rx + rw > qx.min()) & (ry < qy.max() + h) & (ry + rh > qy.min())
            hit = overlaps_any(qx, qy, w, h, rx[near], ry[near], rw[near], rh[near])
            free = np.flatnonzero(~hit)
            if len(free):
                return float(ax[lo + free[0]]), float(ay[lo + free[0]])
        if kx == len(cx) and ky == len(cy):
            return None
        done_x, done_y = kx, ky
        kx, ky = min(len(cx), kx * 2), min(len(cy), ky * 2)
