"""The shift move's operators, which global moves and swaps share: the weighted median of a cell's HPWL
breakpoints (its optimal lower-left coordinate with the other pins fixed) and the x gain of moving cells.
Two backends, the same numbers in the same order (the numpy reference is tested against the numba kernels
in tests/placer/test_kernels.py)."""

from __future__ import annotations

import math

import numpy as np

from flow.placer.ops.cellnets import CellNets, span
from flow.placer.ops.jit import kernel, prange


def median_numpy(nl: CellNets, sel: np.ndarray, lo_n: np.ndarray, hi_n: np.ndarray, omin_p: np.ndarray,
                 omax_p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted median of the HPWL breakpoints of each selected cell slot (its nets' other pins spanning
    lo_n..hi_n, its pins omin_p..omax_p from its corner). Returns (has breakpoints mask, target)."""
    pm = np.zeros(nl.n_cells, bool)
    pm[sel] = True
    pk = pm[nl.pair_cell]
    pc, pn = nl.pair_cell[pk], nl.pair_net[pk]
    omin, omax, pw = omin_p[pk], omax_p[pk], nl.pair_w[pk]
    lo, hi = lo_n[pn], hi_n[pn]
    has = np.isfinite(lo)
    bc = np.concatenate([pc[has], pc[has]])
    bv = np.concatenate([(lo - omin)[has], (hi - omax)[has]])
    bw = np.concatenate([pw[has], pw[has]])
    o = np.lexsort((bv, bc))
    bc, bv, bw = bc[o], bv[o], bw[o]
    cw = np.cumsum(bw)
    first = np.searchsorted(bc, sel, side="left")
    last = np.searchsorted(bc, sel, side="right")
    ok = last > first
    target = np.zeros(len(sel))
    if ok.any():
        f, lst = first[ok], last[ok]
        base = np.where(f > 0, cw[np.maximum(f - 1, 0)], 0.0)
        half = base + 0.5 * (cw[lst - 1] - base)
        k = np.clip(np.searchsorted(cw, half, side="left"), f, lst - 1)
        k2 = np.clip(np.searchsorted(cw, half, side="right"), f, lst - 1)
        target[ok] = 0.5 * (bv[k] + bv[k2])
    return ok, target


def gain_x_numpy(nl: CellNets, cells_sel: np.ndarray, old_x: np.ndarray, new_x: np.ndarray, lox: np.ndarray,
                 hix: np.ndarray) -> np.ndarray:
    """HPWL gain in x of moving each selected cell slot from old_x to new_x (others fixed)."""
    pk, j, pn, pw = nl.pairs_of(cells_sel)
    lo, hi = lox[pn], hix[pn]
    omin, omax = nl.pair_xmin[pk], nl.pair_xmax[pk]
    before = span(lo, hi, old_x[j] + omin, old_x[j] + omax) * pw
    after = span(lo, hi, new_x[j] + omin, new_x[j] + omax) * pw
    return np.bincount(j, weights=before - after, minlength=len(cells_sel))


def median_numba(nl: CellNets, sel: np.ndarray, lo_n: np.ndarray, hi_n: np.ndarray, omin_p: np.ndarray,
                 omax_p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`median_numpy` by the kernel."""
    ok, target = np.empty(len(sel), bool), np.empty(len(sel))
    _median(np.asarray(sel, np.int64), lo_n, hi_n, omin_p, omax_p, nl.pair_start, nl.pair_net, nl.pair_w, ok,
            target)
    return ok, target


def gain_x_numba(nl: CellNets, cells_sel: np.ndarray, old_x: np.ndarray, new_x: np.ndarray, lox: np.ndarray,
                 hix: np.ndarray) -> np.ndarray:
    """`gain_x_numpy` by the kernel."""
    gain = np.empty(len(cells_sel))
    _gain_x(np.asarray(cells_sel, np.int64), np.asarray(old_x, float), np.asarray(new_x, float), lox, hix,
            nl.pair_xmin, nl.pair_xmax, nl.pair_start, nl.pair_net, nl.pair_w, gain)
    return gain


def _median(sel, lo_n, hi_n, omin_p, omax_p, pair_start, pair_net, pair_w, ok, target):
    """Weighted median of each selected cell's HPWL breakpoints (lo - pin min, hi - pin max of its nets
    with other pins), as `median_numpy`: breakpoints by (cell, value),
    stably, one running weight sum over all of them; fills ok and target. The cells run on the threads,
    each in its own range of the breakpoints; the running sum is one pass in breakpoint order."""
    n_sel = len(sel)
    by_cell = np.argsort(sel, kind="mergesort")
    ends = np.zeros(n_sel + 1, np.int64)
    for r in prange(n_sel):
        c = sel[by_cell[r]]
        n_c = 0
        for q in range(pair_start[c], pair_start[c + 1]):
            if math.isfinite(lo_n[pair_net[q]]):
                n_c += 2
        ends[r + 1] = n_c
    for r in range(n_sel):
        ends[r + 1] += ends[r]
    bv = np.empty(ends[n_sel])
    bw = np.empty(ends[n_sel])
    cw = np.empty(ends[n_sel])
    first = np.empty(n_sel, np.int64)
    last = np.empty(n_sel, np.int64)
    for r in prange(n_sel):
        i = by_cell[r]
        first[i] = ends[r]
        last[i] = ends[r + 1]
        _sorted_breakpoints(sel[i], ends[r], lo_n, hi_n, omin_p, omax_p, pair_start, pair_net, pair_w, bv, bw)
    for t in range(len(cw)):
        cw[t] = bw[t] if t == 0 else cw[t - 1] + bw[t]
    for i in prange(n_sel):
        f, lst = first[i], last[i]
        ok[i] = lst > f
        target[i] = 0.0
        if lst > f:
            base = cw[f - 1] if f > 0 else 0.0
            half = base + 0.5 * (cw[lst - 1] - base)
            k = min(max(np.searchsorted(cw, half, side="left"), f), lst - 1)
            k2 = min(max(np.searchsorted(cw, half, side="right"), f), lst - 1)
            target[i] = 0.5 * (bv[k] + bv[k2])


def _sorted_breakpoints(c, f, lo_n, hi_n, omin_p, omax_p, pair_start, pair_net, pair_w, bv, bw):
    """Cell c's breakpoints (lows, then highs, of its nets with other pins) into bv / bw from f on,
    stably insertion-sorted by value."""
    pos = f
    for half in range(2):
        for q in range(pair_start[c], pair_start[c + 1]):
            net = pair_net[q]
            if math.isfinite(lo_n[net]):
                bv[pos] = lo_n[net] - omin_p[q] if half == 0 else hi_n[net] - omax_p[q]
                bw[pos] = pair_w[q]
                pos += 1
    for t in range(f + 1, pos):
        v, u = bv[t], bw[t]
        r = t
        while r > f and bv[r - 1] > v:
            bv[r], bw[r] = bv[r - 1], bw[r - 1]
            r -= 1
        bv[r], bw[r] = v, u


_sorted_breakpoints = kernel(_sorted_breakpoints, inline=True)


def _gain_x(sel, old_x, new_x, lox, hix, omin_p, omax_p, pair_start, pair_net, pair_w, gain):
    """HPWL gain in x of moving each selected cell from old_x to new_x, its pairs summed in pair order
    (`gain_x_numpy`)."""
    for i in prange(len(sel)):
        g = 0.0
        for q in range(pair_start[sel[i]], pair_start[sel[i] + 1]):
            net = pair_net[q]
            lo, hi, w = lox[net], hix[net], pair_w[q]
            before = (max(hi, old_x[i] + omax_p[q]) - min(lo, old_x[i] + omin_p[q])) * w
            after = (max(hi, new_x[i] + omax_p[q]) - min(lo, new_x[i] + omin_p[q])) * w
            g += before - after
        gain[i] = g


_median = kernel(_median, parallel=True)
_gain_x = kernel(_gain_x, parallel=True)
