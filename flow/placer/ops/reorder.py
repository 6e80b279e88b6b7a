"""Reordering (DREAMPlace's K-reorder way, by rows): every window of k consecutive cells of a segment, one
after the other along it, takes its cells' best order with the gaps kept in place. The rows go in phases
(row index mod PHASES); within a phase every segment runs on its own against the placement the phase
began with (its own earlier windows seen, the other segments of the phase not), so the segments of a
phase run on numba's threads and the moves are the same at every thread count. One backend, the numba
kernel `reorder_rows`, on either cell backend; its reference is its own Python source run as Python
(`reorder_rows.py_func`, which tests/placer/test_legalize_detailed.py holds to the compiled kernel, move
for move, at several part counts)."""

from __future__ import annotations

import itertools
import math

import numpy as np

from flow.placer.ops.cellnets import CellNets
from flow.placer.ops.jit import kernel, prange, thread_count

# a net of more than this many pins keeps its exact x extent, and a window scans it only when its cells can
# reach its ends (the same moves as scanning every net: tested)
EXTENT_CACHE_PINS = 16
# rows r and r + 1 .. r + 3 never run in one phase: with fewer phases the rows of a net undo each other's moves
# pass after pass (ibm03: 132 windows still changing at the sixth pass with 2, 36 with 4; benchmarks/results)
PHASES = 4


def reorder(nl: CellNets, order: np.ndarray, s_sorted: np.ndarray, window: int, x: np.ndarray, cells: np.ndarray,
            w: np.ndarray, seg_row: np.ndarray, phases: int = PHASES) -> int:
    """Windows of `window` cells every window // 2 (or 1) cells along the row order (`order`, `s_sorted`:
    `flow.placer.ops.rows`) take their best permutation, the rows in `phases` phases (row index `seg_row`
    of each segment, mod phases), every segment of a phase on its own against where the phase began
    (:func:`_reorder_rows`), on numba's threads; moves x in place, returns the windows changed."""
    perms = np.array(list(itertools.permutations(range(window))), np.int64)
    return int(reorder_rows(order.astype(np.int64), s_sorted.astype(np.int64), perms, max(1, window // 2), x, cells,
                            w, nl.pair_start, nl.pair_net, nl.pair_xmin, nl.pair_xmax, nl.pair_w, nl.start, nl.node,
                            nl.ax, nl.n_nodes, EXTENT_CACHE_PINS, (seg_row % phases).astype(np.int64), phases,
                            thread_count()))


def _most_pairs(pair_start):
    """The most (cell, net) pairs of one cell."""
    most = 0
    for c in range(len(pair_start) - 1):
        most = max(most, pair_start[c + 1] - pair_start[c])
    return most


def _add_window_pairs(c, k, ne, pair_start, pair_net, en, ek, eq):
    """Append cell slot c's pairs (member k of a window) to en/ek/eq, kept sorted by net (stable insertion);
    returns the new count."""
    for q in range(pair_start[c], pair_start[c + 1]):
        t = ne
        while t > 0 and en[t - 1] > pair_net[q]:
            en[t], ek[t], eq[t] = en[t - 1], ek[t - 1], eq[t - 1]
            t -= 1
        en[t], ek[t], eq[t] = pair_net[q], k, q
        ne += 1
    return ne


def _perm_positions(xs, ws, perms, cg, newx, cost):
    """newx[p, k]: member k's x under permutation p, the window's cells packed from xs[0] with its gaps kept
    in place; zeroes cost."""
    window = len(xs)
    cg[0] = 0.0
    for k in range(1, window):
        gap = xs[k] - (xs[k - 1] + ws[k - 1])
        cg[k] = gap if k == 1 else cg[k - 1] + gap
    for p in range(len(perms)):
        cum = 0.0
        for j in range(window):
            if j == 1:
                cum = ws[perms[p, 0]]
            elif j > 1:
                cum = cum + ws[perms[p, j - 1]]
            newx[p, perms[p, j]] = xs[0] + cum + cg[j]
        cost[p] = 0.0


def _add_net_cost(a, b, lo, hi, newx, ek, eq, pair_xmin, pair_xmax, pair_w, cost):
    """Add to cost[p] the x span of the net whose window pairs are a:b, its other pins spanning (lo, hi)."""
    for p in range(len(cost)):
        gmin = math.inf
        gmax = -math.inf
        for t in range(a, b):
            v = newx[p, ek[t]]
            gmin = min(gmin, v + pair_xmin[eq[t]])
            gmax = max(gmax, v + pair_xmax[eq[t]])
        cost[p] += (max(hi, gmax) - min(lo, gmin)) * pair_w[eq[a]]


def _best_perm(cost):
    """The costs in whole millionths (as `flow.placer.ops.ism.tie_units`, in place) and the first least."""
    for p in range(len(cost)):
        cost[p] = math.floor(cost[p] * 1e6 + 0.5)
    best = 0
    for p in range(1, len(cost)):
        if cost[p] < cost[best]:
            best = p
    return best


_most_pairs = kernel(_most_pairs, inline=True)
_add_window_pairs = kernel(_add_window_pairs, inline=True)
_perm_positions = kernel(_perm_positions, inline=True)
_add_net_cost = kernel(_add_net_cost, inline=True)
_best_perm = kernel(_best_perm, inline=True)


def _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving):
    """(lo, hi) of net's pins in x, the `moving` nodes' pins left out."""
    lo = math.inf
    hi = -math.inf
    e = net_start[net + 1] if net + 1 < n_net else n_pin
    for t in range(net_start[net], e):
        v = pin_node[t]
        if not moving[v]:
            px = x[v] + pin_ax[t]
            lo = min(lo, px)
            hi = max(hi, px)
    return lo, hi


_net_span_x = kernel(_net_span_x, inline=True)


def _window_costs(ne, en, ek, eq, xs, ws, newx, cost, scanned, net_lo, net_hi, net_start, pin_node, pin_ax,
                  pair_xmin, pair_xmax, pair_w, xv, moving, big):
    """Add to cost[p] every window net's span under permutation p (its ne pairs en/ek/eq, sorted by net; the
    members' x newx[p]), its other pins at `xv` (the `moving` members left out). A net of more than `big`
    pins whose extent (net_lo, net_hi) the window cannot reach is skipped; the large nets scanned go to
    `scanned`, their count returned."""
    n_pin = len(pin_node)
    n_net = len(net_start)
    window = len(xs)
    x_end = xs[window - 1] + ws[window - 1]
    n_scanned = 0
    a = 0
    while a < ne:
        net = en[a]
        b = a + 1
        while b < ne and en[b] == net:
            b += 1
        e = net_start[net + 1] if net + 1 < n_net else n_pin
        if e - net_start[net] > big:
            reach_lo = math.inf
            reach_hi = -math.inf
            for t in range(a, b):
                reach_lo = min(reach_lo, xs[0] + pair_xmin[eq[t]])
                reach_hi = max(reach_hi, x_end + pair_xmax[eq[t]])
            if reach_lo > net_lo[net] and reach_hi < net_hi[net]:
                a = b
                continue  # its span is the same for every permutation
            scanned[n_scanned] = net
            n_scanned += 1
        lo, hi = _net_span_x(net, net_start, pin_node, pin_ax, xv, n_pin, n_net, moving)
        _add_net_cost(a, b, lo, hi, newx, ek, eq, pair_xmin, pair_xmax, pair_w, cost)
        a = b
    return n_scanned


_window_costs = kernel(_window_costs, inline=True)


def _reorder_part(r0, r1, runs, run_start, order, perms, stride, x, x0, cells, w, pair_start, pair_net,
                  pair_xmin, pair_xmax, pair_w, net_start, pin_node, pin_ax, big, net_lo0, net_hi0):
    """The segments of runs r0..r1-1 (`run_start`: each segment's first index in `order`), one after the
    other, each as if it were alone: its windows see its own cells where its earlier windows put them and
    every other cell where the phase began (x0), so a segment's moves do not depend on which thread or in
    which order the others ran (`xv`, the part's own view: x0 with the current segment's moves). Moves x and
    `order` of those segments; returns the windows changed."""
    n_pin = len(pin_node)
    n_net = len(net_start)
    window = perms.shape[1]
    nperm = len(perms)
    net_lo = net_lo0.copy()  # the large nets' extents as the current segment sees them
    net_hi = net_hi0.copy()
    touched = np.zeros(n_net, np.bool_)
    touched_list = np.empty(n_net, np.int64)
    moving = np.zeros(len(x0), np.bool_)
    xv = x0.copy()
    size = _most_pairs(pair_start) * window
    en = np.empty(size, np.int64)
    ek = np.empty(size, np.int64)
    eq = np.empty(size, np.int64)
    scanned = np.empty(size, np.int64)
    mem = np.empty(window, np.int64)
    xs = np.empty(window)
    ws = np.empty(window)
    cg = np.empty(window)
    newx = np.empty((nperm, window))
    cost = np.empty(nperm)
    total = 0
    for q in range(r0, r1):
        r = runs[q]
        n_touched = 0
        i = run_start[r]
        end = run_start[r + 1]
        while i + window <= end:
            ne = 0
            for k in range(window):
                c = order[i + k]
                mem[k] = c
                xs[k] = xv[cells[c]]
                ws[k] = w[c]
                moving[cells[c]] = True
                ne = _add_window_pairs(c, k, ne, pair_start, pair_net, en, ek, eq)
            _perm_positions(xs, ws, perms, cg, newx, cost)
            n_scanned = _window_costs(ne, en, ek, eq, xs, ws, newx, cost, scanned, net_lo, net_hi, net_start, pin_node,
                                      pin_ax, pair_xmin, pair_xmax, pair_w, xv, moving, big)
            for k in range(window):
                moving[cells[mem[k]]] = False
            best = _best_perm(cost)
            if best != 0 and cost[0] - cost[best] > 0.5:
                for k in range(window):
                    x[cells[mem[k]]] = xv[cells[mem[k]]] = newx[best, k]
                for j in range(window):
                    order[i + j] = mem[perms[best, j]]
                for t in range(n_scanned):
                    net = scanned[t]
                    net_lo[net], net_hi[net] = _net_span_x(net, net_start, pin_node, pin_ax, xv, n_pin, n_net, moving)
                    if not touched[net]:
                        touched[net] = True
                        touched_list[n_touched] = net
                        n_touched += 1
                total += 1
            i += stride
        for t in range(n_touched):  # the next segment sees every large net, and every cell, as the phase began
            net = touched_list[t]
            net_lo[net], net_hi[net] = net_lo0[net], net_hi0[net]
            touched[net] = False
        for t in range(run_start[r], run_start[r + 1]):
            xv[cells[order[t]]] = x0[cells[order[t]]]
    return total


_reorder_part = kernel(_reorder_part)


def _reorder_rows(order, s_sorted, perms, stride, x, cells, w, pair_start, pair_net, pair_xmin, pair_xmax, pair_w,
                  net_start, pin_node, pin_ax, n_nodes, big, seg_phase, n_phases, parts):
    """Reordering in `n_phases` phases (segment s in phase seg_phase[s]), every segment of a phase on its own
    (:func:`_reorder_part`) against where its phase began, `parts` groups of them of about the same cell
    count on numba's threads: the same moves at every thread count and every `parts`. Windows of
    len(perms[0]) cells every `stride` cells (perms[0]: the identity); moves x and `order` in place, returns
    the windows changed. Costs in whole millionths, as `flow.placer.ops.ism.tie_units`.

    A net of more than `big` pins keeps its exact x extent (lo, hi): a window whose cells' pins cannot
    leave the open interval (lo, hi), whatever their order, leaves its span alone, so it is not scanned
    (its cost is the same for every permutation); one that is scanned has its extent measured again
    after the window moves."""
    n = len(order)
    n_pin = len(pin_node)
    n_net = len(net_start)
    n_runs = 0
    for i in range(n):
        if i == 0 or s_sorted[i] != s_sorted[i - 1]:
            n_runs += 1
    run_start = np.empty(n_runs + 1, np.int64)
    r = 0
    for i in range(n):
        if i == 0 or s_sorted[i] != s_sorted[i - 1]:
            run_start[r] = i
            r += 1
    run_start[n_runs] = n
    x0 = np.empty_like(x)
    no_moving = np.zeros(n_nodes, np.bool_)
    net_lo0 = np.empty(n_net)
    net_hi0 = np.empty(n_net)
    runs = np.empty(n_runs, np.int64)
    total = 0
    for ph in range(n_phases):
        n_ph = 0
        cells_ph = 0
        for r in range(n_runs):
            if seg_phase[s_sorted[run_start[r]]] == ph:
                runs[n_ph] = r
                n_ph += 1
                cells_ph += run_start[r + 1] - run_start[r]
        if n_ph == 0:
            continue
        x0[:] = x
        for net in prange(n_net):
            e = net_start[net + 1] if net + 1 < n_net else n_pin
            if e - net_start[net] > big:
                net_lo0[net], net_hi0[net] = _net_span_x(net, net_start, pin_node, pin_ax, x0, n_pin, n_net,
                                                         no_moving)
        n_parts = max(1, min(parts, n_ph))
        part_run = np.empty(n_parts + 1, np.int64)  # runs[part_run[p]:part_run[p + 1]]: about equal cell counts
        part_run[0] = 0
        q = 0
        seen = 0
        for p in range(1, n_parts):
            while q < n_ph and seen < (cells_ph * p) // n_parts:
                seen += run_start[runs[q] + 1] - run_start[runs[q]]
                q += 1
            part_run[p] = q
        part_run[n_parts] = n_ph
        totals = np.zeros(n_parts, np.int64)
        for p in prange(n_parts):
            totals[p] = _reorder_part(part_run[p], part_run[p + 1], runs, run_start, order, perms, stride,
                                      x, x0, cells, w, pair_start, pair_net, pair_xmin, pair_xmax, pair_w, net_start,
                                      pin_node, pin_ax, big, net_lo0, net_hi0)
        total += totals.sum()
    return total


reorder_rows = kernel(_reorder_rows, parallel=True)
