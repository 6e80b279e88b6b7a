"""The row structure of detailed placement: the cells by (segment, x), each one's segment, its left and right
bounds (the neighbours or the segment's ends) and its rank in the segment. Two backends, the same arrays
(the numpy reference is tested against the numba kernel in tests/placer/test_kernels.py); the kernel starts
from the last call's order (`RowMemo`), about linear when few cells moved."""

from __future__ import annotations

import numpy as np

from flow.placer.ops.jit import kernel, prange
from flow.placer.ops.segments import Segments

# (order, segment of each in order, left bound, right bound, rank in the segment)
Rows = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class RowMemo:
    """The last call's row order and each cell's segment: the numba kernel's start for the next call."""

    def __init__(self, n_cells: int):
        self.order = np.zeros(0, np.int64)
        self.sid = np.zeros(n_cells, np.int64)


def _keys(cx: np.ndarray, cy: np.ndarray, seg: Segments) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The segments' keys (y * 1e9 + xl), their sorting order and the cells' keys."""
    key = seg.y * 1e9 + seg.xl
    return key, np.argsort(key), cy * 1e9 + cx


def rows_numpy(cx: np.ndarray, cy: np.ndarray, w: np.ndarray, seg: Segments, memo: RowMemo) -> Rows:
    """Cells (lower-left cx, cy, width w) sorted by (segment, x); segment of each; left/right bounds of each
    cell; rank in its segment (`memo` unused)."""
    key, so, ck = _keys(cx, cy, seg)
    pos = np.searchsorted(key[so], ck, side="right") - 1
    sid = so[np.clip(pos, 0, len(so) - 1)]
    order = np.lexsort((cx, sid))
    s_sorted = sid[order]
    same_prev = np.r_[False, s_sorted[1:] == s_sorted[:-1]]
    same_next = np.r_[s_sorted[1:] == s_sorted[:-1], False]
    xs = cx[order]
    ws = w[order]
    left = np.where(same_prev, np.r_[0.0, xs[:-1] + ws[:-1]], seg.xl[s_sorted])
    right = np.where(same_next, np.r_[xs[1:], 0.0], seg.xh[s_sorted])
    rank = np.arange(len(order)) - np.searchsorted(s_sorted, s_sorted, side="left")
    return order, s_sorted, left, right, rank


def rows_numba(cx: np.ndarray, cy: np.ndarray, w: np.ndarray, seg: Segments, memo: RowMemo) -> Rows:
    """`rows_numpy` by the kernel, seeded by and updating `memo`."""
    key, so, ck = _keys(cx, cy, seg)
    n = len(cx)
    out = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n), np.empty(n), np.empty(n, np.int64)
    _rows(cx, ck, w, key[so], so.astype(np.int64), seg.xl.astype(float), seg.xh.astype(float), memo.order,
          memo.sid, *out)
    memo.order = out[0]
    return out


def _rows(cx, ck, w, key_sorted, so, seg_xl, seg_xh, prev, sid, order, s_sorted, left, right, rank):
    """Cells by (segment, x), stably (np.lexsort): each cell's segment is the last whose sorted key
    (y * 1e9 + xl) is <= ck; fills order, s_sorted, left/right bounds and rank in the segment
    (`rows_numpy`). `prev`: the last call's order (empty: none), the
    segments' cells taken in that order and insertion-sorted by (x, index), a stable sort's order (few
    cells moved: about linear), and `sid` (each cell's segment, in and out) kept where its key still
    brackets ck. The cells' segments and then the segments run on numba's threads, each writing its own
    items."""
    n = len(cx)
    n_seg = len(so)
    seeded = len(prev) == n
    at = np.empty(n_seg, np.int64)
    for p in range(n_seg):
        at[so[p]] = p
    for i in prange(n):
        p = at[sid[i]] if seeded else -1
        if p < 0 or key_sorted[p] > ck[i] or (p + 1 < n_seg and key_sorted[p + 1] <= ck[i]):
            pos = np.searchsorted(key_sorted, ck[i], side="right") - 1
            sid[i] = so[min(max(pos, 0), n_seg - 1)]
    count = np.zeros(n_seg + 1, np.int64)
    for i in range(n):
        count[sid[i] + 1] += 1
    for s in range(n_seg):
        count[s + 1] += count[s]
    fill = count[:n_seg].copy()
    for t in range(n):
        i = prev[t] if seeded else t
        order[fill[sid[i]]] = i
        fill[sid[i]] += 1
    for s in prange(n_seg):  # each segment sorts and fills its own range
        a, b = count[s], count[s + 1]
        if seeded:
            for t in range(a + 1, b):
                i = order[t]
                u = t
                while u > a and (cx[order[u - 1]] > cx[i] or (cx[order[u - 1]] == cx[i] and order[u - 1] > i)):
                    order[u] = order[u - 1]
                    u -= 1
                order[u] = i
        elif b - a > 1:
            part = order[a:b].copy()
            o = np.argsort(cx[part], kind="mergesort")
            for t in range(b - a):
                order[a + t] = part[o[t]]
        for t in range(a, b):
            s_sorted[t] = s
            rank[t] = t - a
            left[t] = seg_xl[s] if t == a else cx[order[t - 1]] + w[order[t - 1]]
            right[t] = seg_xh[s] if t == b - 1 else cx[order[t + 1]]


_rows = kernel(_rows, parallel=True)
