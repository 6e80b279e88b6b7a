"""The cost of cells at candidate places, for global moves and swaps: the weighted HPWL of each cell's nets
with its lower-left at each candidate, the other pins' bbox fixed. Two backends, the same sums in the same
order (the numpy reference is tested against the numba kernel in tests/placer/test_kernels.py)."""

from __future__ import annotations

import numpy as np

from flow.placer.ops.cellnets import CellNets, span, sum_rows
from flow.placer.ops.jit import kernel, prange


def pair_cost_numpy(nl: CellNets, cells_sel: np.ndarray, X: np.ndarray, Y: np.ndarray, lox: np.ndarray,
                    hix: np.ndarray, loy: np.ndarray, hiy: np.ndarray) -> np.ndarray:
    """HPWL of the nets of each selected cell slot with its lower-left at X, Y (n x k candidates)."""
    pk, j, pn, pw = nl.pairs_of(cells_sel)
    xj, yj = X[j], Y[j]
    c = (span(lox[pn][:, None], hix[pn][:, None], xj + nl.pair_xmin[pk][:, None], xj + nl.pair_xmax[pk][:, None])
         + span(loy[pn][:, None], hiy[pn][:, None], yj + nl.pair_ymin[pk][:, None],
                yj + nl.pair_ymax[pk][:, None])) * pw[:, None]
    return sum_rows(j, c, len(cells_sel))


def cost_at_numpy(nl: CellNets, c: np.ndarray, X: np.ndarray, Y: np.ndarray, lox: np.ndarray, hix: np.ndarray,
                  loy: np.ndarray, hiy: np.ndarray) -> np.ndarray:
    """HPWL of the nets of cell slots `c` (may repeat) with lower-left at X, Y (1-D)."""
    ps = nl.pair_start
    cnt = ps[c + 1] - ps[c]
    rep = np.repeat(np.arange(len(c)), cnt)
    off = np.repeat(np.cumsum(cnt) - cnt, cnt)
    pidx = ps[c][rep] + (np.arange(len(rep)) - off)
    pn = nl.pair_net[pidx]
    xj, yj = X[rep], Y[rep]
    v = (span(lox[pn], hix[pn], xj + nl.pair_xmin[pidx], xj + nl.pair_xmax[pidx])
         + span(loy[pn], hiy[pn], yj + nl.pair_ymin[pidx], yj + nl.pair_ymax[pidx])) * nl.pair_w[pidx]
    return np.bincount(rep, weights=v, minlength=len(c))


def pair_cost_numba(nl: CellNets, c: np.ndarray, X: np.ndarray, Y: np.ndarray, lox: np.ndarray, hix: np.ndarray,
                    loy: np.ndarray, hiy: np.ndarray) -> np.ndarray:
    """`pair_cost_numpy` by the kernel (X, Y: n x k)."""
    X, Y = np.broadcast_arrays(np.asarray(X, float), np.asarray(Y, float))
    cost = np.empty(X.shape)
    _pair_cost(np.asarray(c, np.int64), np.ascontiguousarray(X), np.ascontiguousarray(Y), lox, hix, loy, hiy,
               nl.pair_start, nl.pair_net, nl.pair_xmin, nl.pair_xmax, nl.pair_ymin, nl.pair_ymax, nl.pair_w, cost)
    return cost


def cost_at_numba(nl: CellNets, c: np.ndarray, X: np.ndarray, Y: np.ndarray, lox: np.ndarray, hix: np.ndarray,
                  loy: np.ndarray, hiy: np.ndarray) -> np.ndarray:
    """`cost_at_numpy` by the kernel."""
    return pair_cost_numba(nl, c, X[:, None], Y[:, None], lox, hix, loy, hiy)[:, 0]


def _pair_cost(c, X, Y, lox, hix, loy, hiy, pair_start, pair_net, pair_xmin, pair_xmax, pair_ymin, pair_ymax,
               pair_w, cost):
    """cost[i, j]: the weighted HPWL of the nets of cell slot c[i] with its lower-left at X[i, j], Y[i, j]
    (others' bbox lox..hiy), its pairs summed in pair order (`pair_cost_numpy`, `cost_at_numpy`)."""
    for i in prange(len(c)):
        for j in range(X.shape[1]):
            x, y = X[i, j], Y[i, j]
            v = 0.0
            for q in range(pair_start[c[i]], pair_start[c[i] + 1]):
                net = pair_net[q]
                sx = max(hix[net], x + pair_xmax[q]) - min(lox[net], x + pair_xmin[q])
                sy = max(hiy[net], y + pair_ymax[q]) - min(loy[net], y + pair_ymin[q])
                v += (sx + sy) * pair_w[q]
            cost[i, j] = v


_pair_cost = kernel(_pair_cost, parallel=True)
