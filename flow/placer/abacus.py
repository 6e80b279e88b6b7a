"""The cell legalizer's Abacus loop as one compiled kernel (numba), for `flow.placer.legalize`.

The same steps as the Python loop there (`legalize._assign` and `_Seg`, which stay the reference and the
path without numba), on arrays: each segment's clusters are a stack linked through `prev`, a cluster's
cells a list linked through `nxt`, so a merge is O(1). The floating-point operations are the Python
loop's, in its order, so both give the same positions (a test holds them to it).
"""

from __future__ import annotations

import math

import numpy as np

from flow.placer.kernels import _compile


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


_bisect_left = _compile(_bisect_left, inline=True) or _bisect_left
_bisect_right = _compile(_bisect_right, inline=True) or _bisect_right
_trial = _compile(_trial, inline=True) or _trial
_add = _compile(_add, inline=True) or _add
abacus = _compile(_abacus)
