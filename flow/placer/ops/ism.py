"""Independent-set matching's costs (ABCDPlace's ISM): cost[i, j], the weighted HPWL of member i's nets with i
in member slot j of its chunk, and the rule that puts a cell in another's slot (`slot_x`). Two backends, the
same costs to rounding, in whole millionths (`tie_units`) so that ties break alike (the numpy reference is
tested against the numba kernel in tests/placer/test_kernels.py)."""

from __future__ import annotations

import numpy as np

from flow.placer.ops.cellnets import CellNets, span, sum_rows
from flow.placer.ops.jit import kernel, prange
from flow.placer.ops.net_bbox import Box

NO_FIT = 1e30  # the ISM cost of a slot a cell does not fit


def tie_units(cost: np.ndarray) -> np.ndarray:
    """Costs in whole millionths (floor(cost * 1e6 + 0.5), as the numba kernels do), so that the two paths'
    different summation orders cannot break a tie between equal-cost moves differently."""
    return np.floor(cost * 1e6 + 0.5)


def slot_left(x, sl, sr, w, site):
    """Where a cell of width `w` put in a slot at `x` with space [sl, sr] goes: pushed left to end inside
    the space, on the sites counted from sl; it fits where the result is >= sl (scalars or arrays)."""
    return sl + np.floor((np.minimum(x, sr - w) - sl) / site + 1e-9) * site


_slot_left = kernel(slot_left, inline=True)


def slot_x(x, sl, sr, w, site, multi, w_slot=None):
    """ISM: the x of a cell of width `w` put in a slot at `x` with space [sl, sr] (pushed left to end
    inside it, on the sites from sl), and whether it fits (a multi-row cell: only a slot of its own
    width, `w_slot`, at x). Broadcasts; where it does not fit the x is the slot's."""
    tx = slot_left(x, sl, sr, w, site)
    fits = tx >= sl - 1e-9
    if np.any(multi):
        ws = w_slot if w_slot is not None else w
        fits = np.where(multi, ws == w, fits)
        tx = np.where(multi, x, tx)
    return np.where(fits, tx, x), fits


def ism_cost_numpy(nl: CellNets, sel: np.ndarray, box: Box, xs: np.ndarray, ys: np.ndarray,
                   space: tuple[np.ndarray, np.ndarray], w: np.ndarray, site: float, multi: np.ndarray,
                   first_of: np.ndarray, length: np.ndarray, size: int) -> np.ndarray:
    """cost[i, j]: the weighted HPWL of member i's nets (member cell slots `sel`, at xs, ys, widths w, their
    spaces) with i at slot j of its chunk (its x by `slot_x`; slots past the chunk: its first), the slot's y;
    `box`: the other pins' bbox per net."""
    lox, hix, loy, hiy = box
    pk, m, pn, pw = nl.pairs_of(sel)
    jpos = np.arange(size)
    cand = first_of[:, None] + np.where(jpos[None, :] < length[:, None], jpos[None, :], 0)
    tx, _ = slot_x(xs[cand], space[0][cand], space[1][cand], w[:, None], site, multi[:, None], w[cand])
    cx, cy = tx[m], ys[cand[m]]
    s = (span(lox[pn][:, None], hix[pn][:, None], cx + nl.pair_xmin[pk][:, None], cx + nl.pair_xmax[pk][:, None])
         + span(loy[pn][:, None], hiy[pn][:, None], cy + nl.pair_ymin[pk][:, None], cy + nl.pair_ymax[pk][:, None])
         ) * pw[:, None]
    return sum_rows(m, s, len(sel))


def ism_cost_numba(nl: CellNets, sel: np.ndarray, box: Box, xs: np.ndarray, ys: np.ndarray,
                   space: tuple[np.ndarray, np.ndarray], w: np.ndarray, site: float, multi: np.ndarray,
                   first_of: np.ndarray, length: np.ndarray, size: int) -> np.ndarray:
    """`ism_cost_numpy` by the kernel."""
    lox, hix, loy, hiy = box
    pk, m, pn, pw = nl.pairs_of(sel)
    cost = np.zeros((len(sel), size))
    _ism_cost(m, pn, pw, lox, hix, loy, hiy, nl.pair_xmin[pk], nl.pair_xmax[pk], nl.pair_ymin[pk],
              nl.pair_ymax[pk], first_of[m], length[m], xs, ys, space[0], space[1], w, multi, site, cost)
    return cost


def _ism_cost(m, pn, pw, lox, hix, loy, hiy, pxmin, pxmax, pymin, pymax, first, length, xo, yo, sl, sr, wc,
              multi, site, cost):
    """Detailed placement's independent-set matching costs: cost[i, j] = the weighted HPWL of member i's
    nets with i in member slot j of its chunk (slots past the chunk: its first slot): at the slot's y and
    its x pushed left to end in the slot's space [sl, sr], on the sites (`slot_left`; a multi-row
    member at the slot's x), summed over the pin pairs k of member m[k] (net pn[k], weight
    pw[k], pins' extent pxmin..pymax from the cell's corner) against the other pins' bbox lox..hiy
    (`ism_cost_numpy`)."""
    size = cost.shape[1]
    runs = [0]  # a member's pairs are consecutive (pairs by cell): one run each, on the threads
    for k in range(1, len(m)):
        if m[k] != m[k - 1]:
            runs.append(k)
    runs.append(len(m))
    for r in prange(len(runs) - 1):
        for k in range(runs[r], runs[r + 1]):
            _ism_pair(k, m, pn, pw, lox, hix, loy, hiy, pxmin, pxmax, pymin, pymax, first, length, xo, yo, sl, sr,
                      wc, multi, site, cost, size)


def _ism_pair(k, m, pn, pw, lox, hix, loy, hiy, pxmin, pxmax, pymin, pymax, first, length, xo, yo, sl, sr, wc,
              multi, site, cost, size):
    """Pair k's term of `_ism_cost` added into its member's row."""
    i, f, n, net, w = m[k], first[k], length[k], pn[k], pw[k]
    for j in range(size):
        c = f + j if j < n else f
        x = xo[c]
        if not multi[i]:
            t = _slot_left(x, sl[c], sr[c], wc[i], site)
            if t >= sl[c] - 1e-9:
                x = t
        sx = max(hix[net], x + pxmax[k]) - min(lox[net], x + pxmin[k])
        sy = max(hiy[net], yo[c] + pymax[k]) - min(loy[net], yo[c] + pymin[k])
        cost[i, j] += (sx + sy) * w


_ism_pair = kernel(_ism_pair, inline=True)
_ism_cost = kernel(_ism_cost, parallel=True)
