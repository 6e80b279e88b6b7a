"""Grid and rectangle helpers for the macro legalizer: the site/row lattice and overlap tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flow.design import Design
from flow.errors import PlacementError

EPS = 1e-6


@dataclass(frozen=True)
class Grid:
    """The legal lattice: x = x0 + i*sx (sites), y = y0 + j*sy (row boundaries), inside [x0, xh] x [y0, yh]."""

    x0: float
    y0: float
    xh: float
    yh: float
    sx: float
    sy: float

    def to_ix(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, float) - self.x0) / self.sx

    def to_iy(self, y: np.ndarray) -> np.ndarray:
        return (np.asarray(y, float) - self.y0) / self.sy

    def from_ix(self, i: np.ndarray) -> np.ndarray:
        return self.x0 + np.asarray(i, float) * self.sx

    def from_iy(self, j: np.ndarray) -> np.ndarray:
        return self.y0 + np.asarray(j, float) * self.sy

    def max_ix(self, w: np.ndarray) -> np.ndarray:
        """Largest grid index at which a width-`w` object still ends inside the core."""
        return np.floor((self.xh - np.asarray(w, float) - self.x0) / self.sx + EPS)

    def max_iy(self, h: np.ndarray) -> np.ndarray:
        return np.floor((self.yh - np.asarray(h, float) - self.y0) / self.sy + EPS)

    def on_grid(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        ix, iy = self.to_ix(x), self.to_iy(y)
        return (np.abs(ix - np.round(ix)) < 1e-6) & (np.abs(iy - np.round(iy)) < 1e-6)


def grid_of(design: Design) -> Grid:
    """The site grid of the design's rows; rows must share one height and lie on a uniform pitch."""
    r = design.rows
    if len(r) == 0:
        raise PlacementError(f"{design.name}: no placement rows, cannot legalize macros")
    xl, yl, xh, yh = design.core
    vals, counts = np.unique(r.site_spacing, return_counts=True)
    sx = float(vals[np.argmax(counts)])
    sy = r.row_height
    if sx <= 0 or sy <= 0:
        raise PlacementError(f"{design.name}: non-positive site spacing {sx} or row height {sy}")
    steps = (r.y - yl) / sy
    if np.abs(steps - np.round(steps)).max() > 1e-6:
        raise PlacementError(f"{design.name}: rows are not on a uniform {sy}-unit pitch; macro legalization needs one")
    return Grid(xl, yl, xh, yh, sx, sy)


def overlap_pairs(
    x: np.ndarray, y: np.ndarray, w: np.ndarray, h: np.ndarray, chunk: int = 2048
) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i < j) of rectangles whose interiors overlap (by more than EPS in both axes).

    A sweep over x: rectangles sorted by left edge, each compared (vectorised, in chunks) with the
    following ones whose left edge is left of its right edge.
    """
    n = len(x)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    order = np.argsort(x, kind="stable")
    xs, ys, ws, hs = x[order], y[order], w[order], h[order]
    reach = np.searchsorted(xs, xs + ws - EPS, side="left")  # candidates j in (i, reach_i)
    out_i, out_j = [], []
    span = int((reach - np.arange(n)).max())
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        ii = np.arange(lo, hi)
        k = np.arange(1, max(span, 1))
        jj = ii[:, None] + k[None, :]
        valid = jj < reach[ii, None]
        if not valid.any():
            continue
        a = np.broadcast_to(ii[:, None], jj.shape)[valid]
        b = jj[valid]
        oy = np.minimum(ys[a] + hs[a], ys[b] + hs[b]) - np.maximum(ys[a], ys[b])
        a, b = a[oy > EPS], b[oy > EPS]  # few pairs overlap in y as well: test x on those only
        ox = np.minimum(xs[a] + ws[a], xs[b] + ws[b]) - xs[b]  # xs[b] >= xs[a]: sorted
        hit = ox > EPS
        out_i.append(order[a[hit]])
        out_j.append(order[b[hit]])
    if not out_i:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    lo_, hi_ = np.minimum(i, j), np.maximum(i, j)
    return lo_, hi_


def overlaps_any(
    qx: np.ndarray, qy: np.ndarray, w: float, h: float, rx: np.ndarray, ry: np.ndarray, rw: np.ndarray, rh: np.ndarray
) -> np.ndarray:
    """For candidate lower-left corners (qx, qy) of a w x h box: does it overlap any rectangle r?"""
    if len(rx) == 0:
        return np.zeros(len(qx), dtype=bool)
    ox = np.minimum(qx[:, None] + w, (rx + rw)[None, :]) - np.maximum(qx[:, None], rx[None, :])
    oy = np.minimum(qy[:, None] + h, (ry + rh)[None, :]) - np.maximum(qy[:, None], ry[None, :])
    return ((ox > EPS) & (oy > EPS)).any(axis=1)
