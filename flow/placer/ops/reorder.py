"""Sequential reordering (DREAMPlace's K-reorder way): every window of k consecutive cells of a segment, one
after the other, takes its cells' best order with the gaps kept in place, its nets' other pins where they
are now. One backend, the numba kernel `reorder_seq`, on either cell backend; its reference is its own
Python source run as Python (`reorder_seq.py_func`, which tests/placer/test_legalize_detailed.py holds to
the compiled kernel, move for move)."""

from __future__ import annotations

import itertools
import math

import numpy as np

from flow.placer.ops.cellnets import CellNets
from flow.placer.ops.jit import kernel

# a net of more than this many pins keeps its exact x extent, and a window scans it only when its cells can
# reach its ends (the same moves as scanning every net: tested)
EXTENT_CACHE_PINS = 16


def reorder(nl: CellNets, order: np.ndarray, s_sorted: np.ndarray, window: int, x: np.ndarray, cells: np.ndarray,
            w: np.ndarray) -> int:
    """Windows of `window` cells every window // 2 (or 1) cells along the row order (`order`, `s_sorted`:
    `flow.placer.ops.rows`) take their best permutation; moves x in place, returns the windows changed."""
    perms = np.array(list(itertools.permutations(range(window))), np.int64)
    moving = np.zeros(nl.n_nodes, np.bool_)
    return int(reorder_seq(order.astype(np.int64), s_sorted.astype(np.int64), perms, max(1, window // 2), x, cells,
                           w, nl.pair_start, nl.pair_net, nl.pair_xmin, nl.pair_xmax, nl.pair_w, nl.start, nl.node,
                           nl.ax, moving, EXTENT_CACHE_PINS))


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


def _reorder_seq(order, s_sorted, perms, stride, x, cells, w, pair_start, pair_net, pair_xmin, pair_xmax, pair_w,
                 net_start, pin_node, pin_ax, moving, big):
    """Sequential reordering, window by window along each segment (`order`: cell slots by segment and
    x, `s_sorted` their segments), windows of len(perms[0]) cells every `stride` cells: each window's
    best permutation of its cells with the gaps kept (perms[0]: the identity), its nets' other pins at
    their current x (so every window counts, none waits for an independent set); moves x and `order` in
    place, returns the windows changed. `moving`: all False scratch over nodes. Costs in whole
    millionths, as `flow.placer.ops.ism.tie_units`.

    A net of more than `big` pins keeps its exact x extent (lo, hi): a window whose cells' pins cannot
    leave the open interval (lo, hi), whatever their order, leaves its span alone, so it is not scanned
    (its cost is the same for every permutation); one that is scanned has its extent measured again
    after the window moves."""
    n = len(order)
    window = perms.shape[1]
    nperm = len(perms)
    n_pin = len(pin_node)
    n_net = len(net_start)
    net_lo = np.empty(n_net)
    net_hi = np.empty(n_net)
    for net in range(n_net):
        e = net_start[net + 1] if net + 1 < n_net else n_pin
        if e - net_start[net] > big:
            net_lo[net], net_hi[net] = _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving)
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
    i = 0
    while i + window <= n:
        if s_sorted[i + window - 1] != s_sorted[i]:
            i += 1  # the window would cross into the next segment: start over at its first cell
            while i < n and s_sorted[i] == s_sorted[i - 1]:
                i += 1
            continue
        ne = 0
        for k in range(window):
            c = order[i + k]
            mem[k] = c
            xs[k] = x[cells[c]]
            ws[k] = w[c]
            moving[cells[c]] = True
            ne = _add_window_pairs(c, k, ne, pair_start, pair_net, en, ek, eq)
        _perm_positions(xs, ws, perms, cg, newx, cost)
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
            lo, hi = _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving)
            _add_net_cost(a, b, lo, hi, newx, ek, eq, pair_xmin, pair_xmax, pair_w, cost)
            a = b
        for k in range(window):
            moving[cells[mem[k]]] = False
        best = _best_perm(cost)
        if best != 0 and cost[0] - cost[best] > 0.5:
            for k in range(window):
                x[cells[mem[k]]] = newx[best, k]
            for j in range(window):
                order[i + j] = mem[perms[best, j]]
            for t in range(n_scanned):
                net = scanned[t]
                net_lo[net], net_hi[net] = _net_span_x(net, net_start, pin_node, pin_ax, x, n_pin, n_net, moving)
            total += 1
        i += stride
    return total


reorder_seq = kernel(_reorder_seq)
