"""The cell legalizer's Abacus row search (Spindler et al.), for `flow.placer.legalize`: each cell, in the
given order, goes to the segment (nearest rows first) where the Abacus cluster collapse raises the row's
weighted squared displacement least (`quadratic`), or where its own move is least; cluster positions are
then rounded to sites, members side by side. Two backends (`flow.placer.ops.backend` picks one), the same
positions (tests/placer/test_legalize_detailed.py holds them to it, every cost and order):

- "numpy": the Python loop (`_Seg`, `_assign`), the reference: plain Python scalars, clusters as lists.
- "numba": the same steps as one compiled kernel on arrays: each segment's clusters a stack linked
  through `prev`, a cluster's cells a list linked through `nxt`, so a merge is O(1); the floating-point
  operations are the Python loop's, in its order.

Both return (x, y, -1), or (x, y, i) where cell i (in `order`) fits no segment.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from flow.design import Design
from flow.placer.ops.jit import kernel
from flow.placer.ops.segments import Segments

# ----- the reference: Python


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


def abacus_python(d: Design, seg: Segments, order: np.ndarray, x0, y0, wc, ew, *, row_search: int,
                  dy_factor: float, quadratic: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """The row search by the Python loop (the reference)."""
    segs, bad = _assign(d, seg, order, x0, y0, wc, ew, row_search=row_search, dy_factor=dy_factor,
                        quadratic=quadratic)
    if bad >= 0:
        return np.empty(len(x0)), np.empty(len(x0)), bad
    x, y = _positions(segs, seg, wc)
    return x, y, -1


def _assign(d: Design, seg: Segments, order: np.ndarray, x0, y0, wc, ew, *, row_search: int, dy_factor: float,
            quadratic: bool) -> tuple[list[_Seg], int]:
    """Append every cell (in `order`) to its cheapest segment, rows scanned outward from its own; (the
    segments, -1), or the first cell that fits none."""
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
            return segs, ci
        segs[best].add(ci, xc, wi, ei)
    return segs, -1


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


# ----- numba


def _bisect_left(a, v):
    lo, hi = 0, len(a)
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


def _bisect_right(a, lo, hi, v):
    """bisect.bisect_right on a[lo:hi], as an index from lo."""
    b, e = lo, hi
    while b < e:
        mid = (b + e) // 2
        if v < a[mid]:
            e = mid
        else:
            b = mid + 1
    return b - lo


def _trial(s, x, w, ei, seg_xl, seg_xh, top, prev, cx, ce, cq, cc, cw):
    """legalize._Seg.trial: (x the cell would get, rise of the weighted squared displacement)."""
    lo, hi = seg_xl[s], seg_xh[s]
    e, q, c, wsum = ei, ei * x, ei * x * x, w
    before = 0.0
    k = top[s]
    pos = min(max(q / e, lo), hi - wsum)
    while k >= 0 and cx[k] + cw[k] > pos:
        ek, qk, wk, xk = ce[k], cq[k], cw[k], cx[k]
        before += ek * xk * xk - 2.0 * qk * xk + cc[k]
        c = cc[k] + c - 2.0 * wk * q + wk * wk * e
        q = qk + q - e * wk
        e += ek
        wsum += wk
        pos = min(max(q / e, lo), hi - wsum)
        k = prev[k]
    return pos + wsum - w, e * pos * pos - 2.0 * q * pos + c - before


def _add(s, cell, x, w, ei, seg_xl, seg_xh, used, top, prev, cx, ce, cq, cc, cw, head, tail, nxt):
    """legalize._Seg.add: a new cluster of `cell`, collapsed into the ones before it while they overlap."""
    lo, hi = seg_xl[s], seg_xh[s]
    used[s] += w
    cx[cell] = min(max(x, lo), hi - w)
    ce[cell], cq[cell], cc[cell], cw[cell] = ei, ei * x, ei * x * x, w
    head[cell], tail[cell] = cell, cell
    prev[cell] = top[s]
    top[s] = cell
    while prev[top[s]] >= 0 and cx[prev[top[s]]] + cw[prev[top[s]]] > cx[top[s]]:
        t = top[s]
        p = prev[t]
        wk = cw[p]
        cc[p] += cc[t] - 2.0 * wk * cq[t] + wk * wk * ce[t]
        cq[p] += cq[t] - ce[t] * wk
        ce[p] += ce[t]
        cw[p] += cw[t]
        nxt[tail[p]] = head[t]
        tail[p] = tail[t]
        top[s] = p
        cx[p] = min(max(cq[p] / ce[p], lo), hi - cw[p])


def _abacus(order, x0, y0, wc, ew, seg_xl, seg_xh, seg_y, seg_site, row_ptr, row_seg, row_left, ys_sorted,
            row_of_y, row_search, dy_factor, quadratic, x_out, y_out):
    """Legalize the cells (in `order`) into the segments; fills x_out, y_out and returns -1, or the first
    cell that fits no segment. Rows: row_ptr/row_seg/row_left (each row's segments by xl), ys_sorted and
    row_of_y (rows by y)."""
    n_cell = len(x0)
    n_seg = len(seg_xl)
    nrows = len(ys_sorted)
    used = np.zeros(n_seg)
    top = np.full(n_seg, -1, np.int64)
    prev = np.full(n_cell, -1, np.int64)
    head = np.full(n_cell, -1, np.int64)
    tail = np.full(n_cell, -1, np.int64)
    nxt = np.full(n_cell, -1, np.int64)
    cx = np.zeros(n_cell)
    ce = np.zeros(n_cell)
    cq = np.zeros(n_cell)
    cc = np.zeros(n_cell)
    cw = np.zeros(n_cell)
    inf = math.inf
    for ci in order:
        xc, yc, wi, ei = x0[ci], y0[ci], wc[ci], ew[ci]
        best, best_cost = -1, inf
        r0 = min(max(_bisect_left(ys_sorted, yc), 0), nrows - 1)
        lo_i, hi_i = r0 - 1, r0
        tried = 0
        while lo_i >= 0 or hi_i < nrows:
            dlo = abs(ys_sorted[lo_i] - yc) if lo_i >= 0 else inf
            dhi = abs(ys_sorted[hi_i] - yc) if hi_i < nrows else inf
            if dlo <= dhi:
                ri, dy = row_of_y[lo_i], dlo * dy_factor
                lo_i -= 1
            else:
                ri, dy = row_of_y[hi_i], dhi * dy_factor
                hi_i += 1
            if quadratic:
                dy = ei * dy * dy
            if dy >= best_cost or (tried >= 2 * row_search and best >= 0):
                break
            tried += 1
            a, b = row_ptr[ri], row_ptr[ri + 1]
            j = _bisect_right(row_left, a, b, xc) - 1
            for step in range(5):
                jj = j + (0, 1, -1, 2, -2)[step]
                if jj < 0 or jj >= b - a:
                    continue
                s = row_seg[a + jj]
                if used[s] + wi > seg_xh[s] - seg_xl[s] + 1e-9:
                    continue
                gap = max(seg_xl[s] - xc, xc + wi - seg_xh[s], 0.0)
                if (ei * gap * gap if quadratic else gap) + dy >= best_cost:
                    continue
                pos, rise = _trial(s, xc, wi, ei, seg_xl, seg_xh, top, prev, cx, ce, cq, cc, cw)
                c = (rise if quadratic else abs(pos - xc)) + dy
                if c < best_cost:
                    best, best_cost = s, c
        if best < 0:
            return ci
        _add(best, ci, xc, wi, ei, seg_xl, seg_xh, used, top, prev, cx, ce, cq, cc, cw, head, tail, nxt)
    for s in range(n_seg):
        k = top[s]
        st = seg_site[s]
        while k >= 0:
            px = seg_xl[s] + np.rint((cx[k] - seg_xl[s]) / st) * st
            px = min(max(px, seg_xl[s]), seg_xh[s] - cw[k])
            m = head[k]
            run = 0.0
            while m >= 0:
                x_out[m] = px + run
                y_out[m] = seg_y[s]
                run += wc[m]
                m = nxt[m]
            k = prev[k]
    return -1


_bisect_left = kernel(_bisect_left, inline=True)
_bisect_right = kernel(_bisect_right, inline=True)
_trial = kernel(_trial, inline=True)
_add = kernel(_add, inline=True)
_abacus = kernel(_abacus)


def abacus_numba(d: Design, seg: Segments, order: np.ndarray, x0, y0, wc, ew, *, row_search: int, dy_factor: float,
                 quadratic: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """The row search by the compiled kernel."""
    by_xl = np.argsort(seg.xl, kind="stable")
    row_seg = by_xl[np.argsort(seg.row[by_xl], kind="stable")].astype(np.int64)
    row_ptr = np.concatenate([[0], np.cumsum(np.bincount(seg.row, minlength=len(d.rows)))]).astype(np.int64)
    row_of_y = np.argsort(d.rows.y).astype(np.int64)
    x = np.empty(len(x0))
    y = np.empty(len(x0))
    f = float
    bad = _abacus(order.astype(np.int64), x0, y0, wc.astype(f), ew.astype(f), seg.xl.astype(f), seg.xh.astype(f),
                  seg.y.astype(f), seg.site.astype(f), row_ptr, row_seg, seg.xl[row_seg].astype(f),
                  d.rows.y[row_of_y].astype(f), row_of_y, int(row_search), float(dy_factor), bool(quadratic), x, y)
    return x, y, int(bad)
