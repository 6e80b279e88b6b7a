"""Constraint-graph LP for macro legalization, in grid units (sites in x, rows in y).

Each overlapping pair gets one separation constraint (left-of or below), chosen from the overlap
geometry; obstacles (fixed objects) tighten a macro's bounds. The LP minimises the L1 displacement
from the (snapped) targets with HiGHS. With integer data the constraint matrix is that of a
min-cost tension problem, so the vertex HiGHS returns is integral: no rounding loss on the grid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from flow.macrolegal.geometry import EPS, Grid


@dataclass
class Problem:
    """Movable macros (grid units) and obstacles (core coordinates)."""

    grid: Grid
    w: np.ndarray  # real sizes of the movable macros
    h: np.ndarray
    tx: np.ndarray  # target grid indices (integers as floats)
    ty: np.ndarray
    ox: np.ndarray  # obstacles: real lower-left and size
    oy: np.ndarray
    ow: np.ndarray
    oh: np.ndarray
    seen: dict = field(default_factory=dict, repr=False, compare=False)  # legalize._pairs' answers

    @property
    def m(self) -> int:
        return len(self.w)

    @property
    def wi(self) -> np.ndarray:
        """Width in sites, rounded up: the separation a right neighbour on the grid needs."""
        return np.ceil(self.w / self.grid.sx - EPS)

    @property
    def hi(self) -> np.ndarray:
        return np.ceil(self.h / self.grid.sy - EPS)


def pair_directions(p: Problem, ix: np.ndarray, iy: np.ndarray, a: np.ndarray, b: np.ndarray):
    """For movable pairs (a, b) at grid positions: (first, second, horizontal) such that `first` goes
    left of (horizontal) or below (vertical) `second`, picking the axis that needs the least movement."""
    g = p.grid
    x, y = g.from_ix(ix), g.from_iy(iy)
    cxa, cxb = x[a] + p.w[a] / 2, x[b] + p.w[b] / 2
    cya, cyb = y[a] + p.h[a] / 2, y[b] + p.h[b] / 2
    need_x = (p.w[a] + p.w[b]) / 2 - np.abs(cxa - cxb)
    need_y = (p.h[a] + p.h[b]) / 2 - np.abs(cya - cyb)
    fits_x = (p.wi[a] + p.wi[b]) * g.sx <= g.xh - g.x0 + EPS
    fits_y = (p.hi[a] + p.hi[b]) * g.sy <= g.yh - g.y0 + EPS
    horiz = np.where(fits_x & fits_y, need_x <= need_y, fits_x)
    key_a = np.where(horiz, cxa, cya)
    key_b = np.where(horiz, cxb, cyb)
    a_first = (key_a < key_b) | ((key_a == key_b) & (a < b))
    first = np.where(a_first, a, b)
    second = np.where(a_first, b, a)
    return first, second, horiz


def obstacle_sides(p: Problem, ix: np.ndarray, iy: np.ndarray, k: np.ndarray, o: np.ndarray) -> np.ndarray:
    """Side (0 left, 1 right, 2 below, 3 above) of obstacle `o` that movable `k` is pushed to: the
    cheapest that stays inside the core."""
    g = p.grid
    x, y = g.from_ix(ix[k]), g.from_iy(iy[k])
    w, h = p.w[k], p.h[k]
    left = np.floor(g.to_ix(p.ox[o] - w) + EPS)
    right = np.ceil(g.to_ix(p.ox[o] + p.ow[o]) - EPS)
    below = np.floor(g.to_iy(p.oy[o] - h) + EPS)
    above = np.ceil(g.to_iy(p.oy[o] + p.oh[o]) - EPS)
    cost = np.stack(
        [
            np.abs(g.from_ix(left) - x),
            np.abs(g.from_ix(right) - x),
            np.abs(g.from_iy(below) - y),
            np.abs(g.from_iy(above) - y),
        ],
        axis=1,
    )
    ok = np.stack([left >= 0, right <= g.max_ix(w), below >= 0, above <= g.max_iy(h)], axis=1)
    cost[~ok] = np.inf
    return np.argmin(cost, axis=1)


def bounds_of(p: Problem, obs_k: np.ndarray, obs_o: np.ndarray, obs_side: np.ndarray):
    """Per-macro grid bounds (lx, ux, ly, uy): the core, tightened by the obstacle constraints."""
    g = p.grid
    lx = np.zeros(p.m)
    ly = np.zeros(p.m)
    ux = g.max_ix(p.w)
    uy = g.max_iy(p.h)
    if len(obs_k):
        k, o, s = obs_k, obs_o, obs_side
        w, h = p.w[k], p.h[k]
        sel = s == 0
        np.minimum.at(ux, k[sel], np.floor(g.to_ix(p.ox[o[sel]] - w[sel]) + EPS))
        sel = s == 1
        np.maximum.at(lx, k[sel], np.ceil(g.to_ix(p.ox[o[sel]] + p.ow[o[sel]]) - EPS))
        sel = s == 2
        np.minimum.at(uy, k[sel], np.floor(g.to_iy(p.oy[o[sel]] - h[sel]) + EPS))
        sel = s == 3
        np.maximum.at(ly, k[sel], np.ceil(g.to_iy(p.oy[o[sel]] + p.oh[o[sel]]) - EPS))
    return lx, ux, ly, uy


SPLIT_LP_MACROS = 2000  # from this many macros: the split-shift LP (4-10x faster per solve at 10,000)


def solve(
    p: Problem,
    first: np.ndarray,
    second: np.ndarray,
    horiz: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray] | None:
    """Minimise sum sx*|X - tx| + sy*|Y - ty| under the separation constraints; None if infeasible.
    Two formulations of the same LP (same optimum; HiGHS may pick another vertex among tied optima): with
    SPLIT_LP_MACROS macros or more the split-shift one, else the position + deviation one (which every
    ICCAD04-scale result, and so the committed tables, was made with)."""
    lx, ux, ly, uy = bounds
    if (lx > ux).any() or (ly > uy).any():
        return None
    if p.m >= SPLIT_LP_MACROS:
        return _solve_split(p, first, second, horiz, bounds)
    return _solve_deviation(p, first, second, horiz, bounds)


def _solve_split(p: Problem, first, second, horiz, bounds) -> tuple[np.ndarray, np.ndarray] | None:
    """Each coordinate as target + P - N (P, N >= 0, cost sx or sy each): only the separation rows."""
    m = p.m
    lx, ux, ly, uy = bounds
    t = np.concatenate([p.tx, p.ty])
    lo, hi = np.concatenate([lx, ly]) - t, np.concatenate([ux, uy]) - t  # bounds on the shift P - N
    hz = horiz.astype(bool)
    f = np.where(hz, first, first + m)
    sc = np.where(hz, second, second + m)
    size = np.where(hz, p.wi[first], p.hi[first])
    k = len(f)
    if k == 0:
        z = np.clip(0, lo, hi) + t
        return z[:m], z[m:]
    r = np.arange(k)
    rows = np.concatenate([r, r, r, r])
    cols = np.concatenate([f, sc, f + 2 * m, sc + 2 * m])
    vals = np.concatenate([np.ones(k), -np.ones(k), -np.ones(k), np.ones(k)])
    A = sparse.csr_matrix((vals, (rows, cols)), shape=(k, 4 * m))
    rhs = t[sc] - t[f] - size
    c = np.tile(np.concatenate([np.full(m, p.grid.sx), np.full(m, p.grid.sy)]), 2)
    plo, phi = np.maximum(lo, 0), np.maximum(hi, 0)
    nlo, nhi = np.maximum(-hi, 0), np.maximum(-lo, 0)
    bnd = np.stack([np.concatenate([plo, nlo]), np.concatenate([phi, nhi])], axis=1)
    res = linprog(c, A_ub=A, b_ub=rhs, bounds=bnd, method="highs")
    if res.status != 0:
        return None
    z = t + np.round(res.x[: 2 * m] - res.x[2 * m :])
    return z[:m], z[m:]


def _solve_deviation(p: Problem, first, second, horiz, bounds) -> tuple[np.ndarray, np.ndarray] | None:
    """Positions X, Y and deviations U >= |X - tx|, V >= |Y - ty| (cost sx, sy)."""
    m = p.m
    lx, ux, ly, uy = bounds
    r = np.arange(m)
    X, Y, U, V = r, r + m, r + 2 * m, r + 3 * m
    rows, cols, vals, rhs = [], [], [], []
    n_row = 0

    def add(cols_: list[np.ndarray], vals_: list[float], b: np.ndarray) -> None:
        nonlocal n_row
        k = len(b)
        idx = np.arange(n_row, n_row + k)
        for c, v in zip(cols_, vals_, strict=True):
            rows.append(idx)
            cols.append(c)
            vals.append(np.full(k, v))
        rhs.append(b)
        n_row += k

    add([X, U], [1.0, -1.0], p.tx)
    add([X, U], [-1.0, -1.0], -p.tx)
    add([Y, V], [1.0, -1.0], p.ty)
    add([Y, V], [-1.0, -1.0], -p.ty)
    hz = horiz.astype(bool)
    if hz.any():
        add([X[first[hz]], X[second[hz]]], [1.0, -1.0], -p.wi[first[hz]])
    if (~hz).any():
        add([Y[first[~hz]], Y[second[~hz]]], [1.0, -1.0], -p.hi[first[~hz]])
    A = sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_row, 4 * m)
    )
    c = np.concatenate([np.zeros(2 * m), np.full(m, p.grid.sx), np.full(m, p.grid.sy)])
    lo = np.concatenate([lx, ly, np.zeros(2 * m)])
    hi = np.concatenate([ux, uy, np.full(2 * m, np.inf)])
    res = linprog(c, A_ub=A, b_ub=np.concatenate(rhs), bounds=np.stack([lo, hi], axis=1), method="highs")
    if res.status != 0:
        return None
    z = np.round(res.x)
    return z[:m], z[m : 2 * m]
