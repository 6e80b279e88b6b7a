"""Detailed placement on a legal placement: independent-set matching, row-local reordering and
single-cell shifting. Every move keeps legality (same-size swaps, permutations inside a window
with its gaps kept, shifts between the neighbours) and is taken only when its exact HPWL gain
is positive. Moves of one pass touch pairwise net-disjoint cells (Luby independent sets), so the
gains of a pass add up exactly. Vectorised with numpy; one scipy assignment per matching group.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from flow.design import Design, Placement
from flow.metrics.hpwl import oriented_offsets
from flow.placer.legalize import row_segments
from flow.placer.params import PlacerParams

# sequential reordering keeps the exact x extent of nets of more than this many pins and scans one only when
# a window can reach its ends (the same moves as scanning every net: tested)
EXTENT_CACHE_PINS = 16


def _load_lsap():
    """scipy's linear_sum_assignment from its compiled module alone: `import scipy.optimize`
    costs about 0.4 s of start-up (it loads scipy.linalg, sparse, ...); the extension needs none
    of it. Falls back to the package import."""
    try:
        import glob
        import importlib.machinery
        import importlib.util
        import os

        spec = importlib.util.find_spec("scipy")
        found = glob.glob(os.path.join(os.path.dirname(spec.origin), "optimize", "_lsap.*"))
        path = next(f for f in found if f.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES)))
        loader = importlib.machinery.ExtensionFileLoader("scipy.optimize._lsap", path)
        mod = importlib.util.module_from_spec(importlib.util.spec_from_loader("scipy.optimize._lsap", loader))
        loader.exec_module(mod)
        return mod.linear_sum_assignment
    except Exception:  # noqa: BLE001 - any layout change: the public import
        from scipy.optimize import linear_sum_assignment

        return linear_sum_assignment


_LSAP = None


def linear_sum_assignment(cost: np.ndarray):
    global _LSAP
    if _LSAP is None:
        _LSAP = _load_lsap()
    return _LSAP(cost)


@dataclass
class DPStats:
    hpwl_before: float
    hpwl_after: float
    moves: dict
    seconds: float


class _Netlist:
    """Pins with lower-left-relative anchors, nets (degree >= 2), cell-net pairs."""

    def __init__(self, design: Design, placement: Placement, cells: np.ndarray, kernels: str = "torch"):
        self.kernels = kernels  # "numba": `independent` by flow.placer.kernels.luby
        d = design
        w, h = d.oriented_size(placement.orient)
        ox, oy = oriented_offsets(d.pin_dx, d.pin_dy, placement.orient[d.pin_node])
        deg = d.net_degree
        keep_net = deg >= 2
        pin_net = d.pin_net
        keep = keep_net[pin_net]
        self.node = d.pin_node[keep]
        self.ax = (0.5 * w[self.node] + ox[keep]).astype(float)
        self.ay = (0.5 * h[self.node] + oy[keep]).astype(float)
        new = np.cumsum(keep_net) - 1
        self.net = new[pin_net[keep]]
        self.n_nets = int(keep_net.sum())
        self.weight = d.net_weight[keep_net].astype(float)
        self.start = np.concatenate([[0], np.cumsum(np.bincount(self.net, minlength=self.n_nets))])[:-1]
        self.n_nodes = d.num_nodes
        self.cell_slot = np.full(d.num_nodes, -1, np.int64)
        self.cell_slot[cells] = np.arange(len(cells))
        # (cell, net) pairs
        on_cell = self.cell_slot[self.node] >= 0
        c = self.cell_slot[self.node[on_cell]]
        n = self.net[on_cell]
        key = c * self.n_nets + n
        order = np.argsort(key, kind="stable")
        key_s = key[order]
        first = np.flatnonzero(np.r_[True, key_s[1:] != key_s[:-1]])
        axs, ays = self.ax[on_cell][order], self.ay[on_cell][order]
        self.pair_cell = c[order][first]
        self.pair_net = n[order][first]
        self.pair_xmin = np.minimum.reduceat(axs, first)
        self.pair_xmax = np.maximum.reduceat(axs, first)
        self.pair_ymin = np.minimum.reduceat(ays, first)
        self.pair_ymax = np.maximum.reduceat(ays, first)
        self.pair_w = self.weight[self.pair_net]
        self.pair_start = np.concatenate([[0], np.cumsum(np.bincount(self.pair_cell, minlength=len(cells)))])

    def pins_xy(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[self.node] + self.ax, y[self.node] + self.ay

    def hpwl(self, x: np.ndarray, y: np.ndarray) -> float:
        if self.kernels == "numba":  # the nets' bboxes in one pass, the same sum
            lox, hix, loy, hiy = self.others_bbox(x, y, np.zeros(self.n_nodes, bool))
            return float(((hix - lox + hiy - loy) * self.weight).sum())
        px, py = self.pins_xy(x, y)
        s = self.start
        span = (np.maximum.reduceat(px, s) - np.minimum.reduceat(px, s)
                + np.maximum.reduceat(py, s) - np.minimum.reduceat(py, s))
        return float((span * self.weight).sum())

    def others_bbox(self, x: np.ndarray, y: np.ndarray, moving_node: np.ndarray):
        """Per net bbox of the pins NOT on moving nodes (+inf/-inf when none)."""
        if self.kernels == "numba":
            from flow.placer.kernels import others_bbox

            box = tuple(np.empty(self.n_nets) for _ in range(4))
            others_bbox(x, y, self.node, self.ax, self.ay, self.start, moving_node, *box)
            return box
        px, py = self.pins_xy(x, y)
        mv = moving_node[self.node]
        s = self.start
        lox = np.minimum.reduceat(np.where(mv, np.inf, px), s)
        hix = np.maximum.reduceat(np.where(mv, -np.inf, px), s)
        loy = np.minimum.reduceat(np.where(mv, np.inf, py), s)
        hiy = np.maximum.reduceat(np.where(mv, -np.inf, py), s)
        return lox, hix, loy, hiy

    def independent(self, group_of_node: np.ndarray, n_groups: int, rng: np.random.Generator,
                    rounds: int = 3) -> np.ndarray:
        """Luby: groups (>= 0 in `group_of_node`) whose random priority beats every group they share
        a net with; `rounds` more passes add groups none of whose nets holds a selected group.
        Returns a bool mask over groups. Works on the pins of grouped nodes only (in net order)."""
        prio = rng.permutation(n_groups).astype(np.int64)
        if self.kernels == "numba":
            return self._independent_numba(group_of_node, n_groups, prio, rounds)
        g = group_of_node[self.node]
        on = np.flatnonzero(g >= 0)
        chosen = np.zeros(n_groups, bool)
        if len(on) == 0:
            return chosen
        alive = np.ones(n_groups, bool)
        g_on, net_on = g[on], self.net[on]
        first = np.flatnonzero(np.r_[True, net_on[1:] != net_on[:-1]])  # nets with a grouped pin
        cnet = np.cumsum(np.r_[False, net_on[1:] != net_on[:-1]])  # compact net id of each pin
        prio_on = prio[g_on]
        for _ in range(max(1, rounds)):
            pp = np.where(alive[g_on], prio_on, -1)
            net_max = np.maximum.reduceat(pp, first)
            # a group is a local maximum when none of its nets holds a higher priority
            beaten = np.bincount(g_on, weights=net_max[cnet] > prio_on, minlength=n_groups)
            new = alive & (beaten == 0)
            chosen |= new
            # nets holding a chosen group block every other group on them
            blocked = np.maximum.reduceat(chosen[g_on], first)
            touch = np.zeros(n_groups, bool)
            touch[g_on[blocked[cnet]]] = True
            alive &= ~touch & ~chosen
            if not alive.any():
                break
        return chosen

    def _independent_numba(self, group_of_node: np.ndarray, n_groups: int, prio: np.ndarray,
                           rounds: int) -> np.ndarray:
        """`independent` by flow.placer.kernels (grouped pins compacted, then Luby's rounds)."""
        from flow.placer.kernels import grouped_pins, luby

        chosen = np.zeros(n_groups, bool)
        g_on = np.empty(len(self.node), np.int64)
        first = np.empty(self.n_nets, np.int64)
        n_on, n_first = grouped_pins(np.asarray(group_of_node, np.int64), self.node, self.net, g_on, first)
        if n_on:
            luby(g_on[:n_on], first[:n_first], prio, np.ones(n_groups, bool), chosen, rounds)
        return chosen


def _sum_rows(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """out[i] = sum of values[k] over k with index[k] == i (values 2-D); faster than np.add.at."""
    out = np.zeros((n, values.shape[1]))
    if len(index) == 0:
        return out
    o = np.argsort(index, kind="stable")
    idx = index[o]
    first = np.flatnonzero(np.r_[True, idx[1:] != idx[:-1]])
    out[idx[first]] = np.add.reduceat(values[o], first, axis=0)
    return out


_NO_FIT = 1e30  # the ISM cost of a slot a cell does not fit


def _tie_units(cost: np.ndarray) -> np.ndarray:
    """Costs in whole millionths (floor(cost * 1e6 + 0.5), as the numba kernels do), so that the two paths'
    different summation orders cannot break a tie between equal-cost moves differently."""
    return np.floor(cost * 1e6 + 0.5)


def _slot_x(x, sl, sr, w, site, multi, w_slot=None):
    """ISM: the x of a cell of width `w` put in a slot at `x` with space [sl, sr] (pushed left to end
    inside it, on the sites from sl), and whether it fits (a multi-row cell: only a slot of its own
    width, `w_slot`, at x). Broadcasts; where it does not fit the x is the slot's."""
    from flow.placer.kernels import slot_left  # the ISM kernel's rule (numba: lazily imported)

    tx = slot_left(x, sl, sr, w, site)
    fits = tx >= sl - 1e-9
    if np.any(multi):
        ws = w_slot if w_slot is not None else w
        fits = np.where(multi, ws == w, fits)
        tx = np.where(multi, x, tx)
    return np.where(fits, tx, x), fits


def _span(lo, hi, vmin, vmax):
    """HPWL span of a net given the others' bbox and the moving pins' extent."""
    a = np.maximum(hi, vmax) - np.minimum(lo, vmin)
    return a


class DetailedPlacer:
    """Holds the positions and the row structure of a legal placement of `cells`."""

    def __init__(self, design: Design, placement: Placement, cells: np.ndarray, seed: int = 0,
                 kernels: str = "torch"):
        self.kernels = kernels  # "numba": the ISM costs and independent sets by flow.placer.kernels
        self.d = design
        self.p = placement
        self.cells = np.asarray(cells, np.int64)
        self.x = placement.x.astype(float).copy()
        self.y = placement.y.astype(float).copy()
        self.w = design.width[self.cells].astype(float)
        self.h = design.height[self.cells].astype(float)
        self.nl = _Netlist(design, placement, self.cells, kernels)
        self.rng = np.random.default_rng(seed)
        is_cell = np.zeros(design.num_nodes, bool)
        is_cell[self.cells] = True
        wa, ha = design.oriented_size(placement.orient)
        self.seg = row_segments(design, placement, ~is_cell & ~design.terminal_ni & (wa * ha > 0))
        self.moves = {"ism": 0, "reorder": 0, "shift": 0}
        self.ism_gain = 0.0  # the weighted HPWL the ISM passes saved so far
        self._order = np.zeros(0, np.int64)  # the last `_rows` order and segments (numba: the next one's seed)
        self._sid = np.zeros(len(self.cells), np.int64)

    # ----- row structure ----------------------------------------------------------------------
    def _rows(self):
        """Cells sorted by (segment, x); segment of each; left/right bounds of each cell."""
        cx, cy = self.x[self.cells], self.y[self.cells]
        seg = self.seg
        key = seg.y * 1e9 + seg.xl
        so = np.argsort(key)
        ck = cy * 1e9 + cx
        if self.kernels == "numba":
            from flow.placer.kernels import rows

            n = len(cx)
            out = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n), np.empty(n), np.empty(n, np.int64)
            rows(cx, ck, self.w, key[so], so.astype(np.int64), seg.xl.astype(float), seg.xh.astype(float),
                 self._order, self._sid, *out)
            self._order = out[0]
            return out
        pos = np.searchsorted(key[so], ck, side="right") - 1
        sid = so[np.clip(pos, 0, len(so) - 1)]
        order = np.lexsort((cx, sid))
        s_sorted = sid[order]
        same_prev = np.r_[False, s_sorted[1:] == s_sorted[:-1]]
        same_next = np.r_[s_sorted[1:] == s_sorted[:-1], False]
        xs = cx[order]
        ws = self.w[order]
        left = np.where(same_prev, np.r_[0.0, xs[:-1] + ws[:-1]], seg.xl[s_sorted])
        right = np.where(same_next, np.r_[xs[1:], 0.0], seg.xh[s_sorted])
        rank = np.arange(len(order)) - np.searchsorted(s_sorted, s_sorted, side="left")
        return order, s_sorted, left, right, rank

    # ----- moves ------------------------------------------------------------------------------
    def shift(self) -> int:
        """Move independent cells (every other one in its segment) to their optimal x between
        the neighbours (weighted median of the net breakpoints)."""
        nl = self.nl
        total = 0
        for parity in (0, 1):
            order, sid, left, right, rank = self._rows()
            cand = order[rank % 2 == parity]
            g = np.full(nl.n_nodes, -1, np.int64)
            g[self.cells[cand]] = np.arange(len(cand))
            sel = cand[nl.independent(g, len(cand), self.rng)]
            if len(sel) == 0:
                continue
            lb = np.empty(len(self.cells))
            rb = np.empty(len(self.cells))
            lb[order], rb[order] = left, right
            moving = np.zeros(nl.n_nodes, bool)
            moving[self.cells[sel]] = True
            lox, hix, _, _ = nl.others_bbox(self.x, self.y, moving)
            ok, target = self._median(sel, lox, hix, nl.pair_xmin, nl.pair_xmax)
            sel_ok = sel[ok]
            target = target[ok]
            node = self.cells[sel_ok]
            seg_of = np.empty(len(self.cells), np.int64)
            seg_of[order] = sid
            s = seg_of[sel_ok]
            site = self.seg.site[s]
            x0s = self.seg.xl[s]
            lo_b, hi_b = lb[sel_ok], rb[sel_ok] - self.w[sel_ok]
            nx = x0s + np.round((np.clip(target, lo_b, hi_b) - x0s) / site) * site
            nx = np.clip(nx, lo_b, hi_b)
            gain = self._pair_gain_x(sel_ok, self.x[node], nx, lox, hix)
            take = gain > 1e-9
            self.x[node[take]] = nx[take]
            total += int(take.sum())
        self.moves["shift"] += total
        return total

    def _median(self, sel, lo_n, hi_n, omin_p, omax_p):
        """Weighted median of the HPWL breakpoints of each selected cell (the optimal lower-left
        coordinate with the other pins fixed). Returns (has breakpoints mask, target)."""
        nl = self.nl
        if self.kernels == "numba":
            from flow.placer.kernels import median

            ok, target = np.empty(len(sel), bool), np.empty(len(sel))
            median(np.asarray(sel, np.int64), lo_n, hi_n, omin_p, omax_p, nl.pair_start, nl.pair_net, nl.pair_w,
                   ok, target)
            return ok, target
        pm = np.zeros(len(self.cells), bool)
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

    def _pair_cost(self, cells_sel, X, Y, lox, hix, loy, hiy) -> np.ndarray:
        """HPWL of the nets of each selected cell with its lower-left at X, Y (n x k candidates)."""
        nl = self.nl
        if self.kernels == "numba":
            return self._pair_cost_numba(cells_sel, X, Y, lox, hix, loy, hiy)
        pos = np.full(len(self.cells), -1, np.int64)
        pos[cells_sel] = np.arange(len(cells_sel))
        pk = pos[nl.pair_cell] >= 0
        j = pos[nl.pair_cell[pk]]
        pn = nl.pair_net[pk]
        xj, yj = X[j], Y[j]
        c = (_span(lox[pn][:, None], hix[pn][:, None], xj + nl.pair_xmin[pk][:, None], xj + nl.pair_xmax[pk][:, None])
             + _span(loy[pn][:, None], hiy[pn][:, None], yj + nl.pair_ymin[pk][:, None],
                     yj + nl.pair_ymax[pk][:, None])) * nl.pair_w[pk][:, None]
        return _sum_rows(j, c, len(cells_sel))

    def _pair_cost_numba(self, c, X, Y, lox, hix, loy, hiy) -> np.ndarray:
        """`_pair_cost` and `_cost_at` by flow.placer.kernels.pair_cost (X, Y: n x k)."""
        from flow.placer.kernels import pair_cost

        nl = self.nl
        X, Y = np.broadcast_arrays(np.asarray(X, float), np.asarray(Y, float))
        cost = np.empty(X.shape)
        pair_cost(np.asarray(c, np.int64), np.ascontiguousarray(X), np.ascontiguousarray(Y), lox, hix, loy, hiy,
                  nl.pair_start, nl.pair_net, nl.pair_xmin, nl.pair_xmax, nl.pair_ymin, nl.pair_ymax, nl.pair_w, cost)
        return cost

    def _cost_at(self, c: np.ndarray, X: np.ndarray, Y: np.ndarray, lox, hix, loy, hiy) -> np.ndarray:
        """HPWL of the nets of cell slots `c` (may repeat) with lower-left at X, Y (1-D)."""
        nl = self.nl
        if self.kernels == "numba":
            return self._pair_cost_numba(c, X[:, None], Y[:, None], lox, hix, loy, hiy)[:, 0]
        ps = nl.pair_start
        cnt = ps[c + 1] - ps[c]
        rep = np.repeat(np.arange(len(c)), cnt)
        off = np.repeat(np.cumsum(cnt) - cnt, cnt)
        pidx = ps[c][rep] + (np.arange(len(rep)) - off)
        pn = nl.pair_net[pidx]
        xj, yj = X[rep], Y[rep]
        v = (_span(lox[pn], hix[pn], xj + nl.pair_xmin[pidx], xj + nl.pair_xmax[pidx])
             + _span(loy[pn], hiy[pn], yj + nl.pair_ymin[pidx], yj + nl.pair_ymax[pidx])) * nl.pair_w[pidx]
        return np.bincount(rep, weights=v, minlength=len(c))

    def _independent_cells(self) -> np.ndarray:
        """Indices (into self.cells) of a random set of cells that share no net."""
        n = len(self.cells)
        g = np.full(self.nl.n_nodes, -1, np.int64)
        g[self.cells] = np.arange(n)
        return np.flatnonzero(self.nl.independent(g, n, self.rng))

    def global_swap(self) -> int:
        """Swap pairs of same-size, net-disjoint cells when one sits near the other's optimal
        point (rows around it) and the exact gain of the exchange is positive."""
        nl = self.nl
        sel = self._independent_cells()
        if len(sel) < 2:
            return 0
        node = self.cells[sel]
        moving = np.zeros(nl.n_nodes, bool)
        moving[node] = True
        lox, hix, loy, hiy = nl.others_bbox(self.x, self.y, moving)
        okx, tx = self._median(sel, lox, hix, nl.pair_xmin, nl.pair_xmax)
        oky, ty = self._median(sel, loy, hiy, nl.pair_ymin, nl.pair_ymax)
        xs, ys = self.x[node], self.y[node]
        ws, hs = self.w[sel], self.h[sel]
        # sorted lookup table of the set by (size, row, x)
        size_id = np.unique(ws * 1e6 + hs, return_inverse=True)[1]
        ry = np.unique(ys)
        row_id = np.searchsorted(ry, ys)
        key = (size_id * (len(ry) + 2) + row_id).astype(np.float64) * 1e8 + xs
        o = np.argsort(key)
        ks = key[o]
        ti = np.clip(np.searchsorted(ry, ty), 0, len(ry) - 1)
        cand_i, cand_j = [], []
        for dr in (-1, 0, 1):
            r = np.clip(ti + dr, 0, len(ry) - 1)
            q = (size_id * (len(ry) + 2) + r).astype(np.float64) * 1e8 + tx
            k = np.searchsorted(ks, q)
            for kk in (k - 1, k):
                kk = np.clip(kk, 0, len(ks) - 1)
                j = o[kk]
                ok = okx & oky & (size_id[j] == size_id) & (j != np.arange(len(sel)))
                cand_i.append(np.flatnonzero(ok))
                cand_j.append(j[ok])
        ci, cj = np.concatenate(cand_i), np.concatenate(cand_j)
        if len(ci) == 0:
            return 0
        pair = np.unique(np.minimum(ci, cj) * len(sel) + np.maximum(ci, cj))
        ci, cj = pair // len(sel), pair % len(sel)
        si, sj = sel[ci], sel[cj]
        before = self._cost_at(si, xs[ci], ys[ci], lox, hix, loy, hiy) + self._cost_at(sj, xs[cj], ys[cj], lox, hix,
                                                                                        loy, hiy)
        after = self._cost_at(si, xs[cj], ys[cj], lox, hix, loy, hiy) + self._cost_at(sj, xs[ci], ys[ci], lox, hix,
                                                                                       loy, hiy)
        gain = before - after
        good = np.flatnonzero(gain > 1e-9)
        good = good[np.argsort(-gain[good], kind="stable")]
        used = np.zeros(len(sel), bool)
        take = []
        for t in good.tolist():  # greedy matching over the improving pairs
            a, b = ci[t], cj[t]
            if not used[a] and not used[b]:
                used[a] = used[b] = True
                take.append(t)
        if not take:
            return 0
        t = np.asarray(take)
        a, b = node[ci[t]], node[cj[t]]
        xa, ya = self.x[a].copy(), self.y[a].copy()
        self.x[a], self.y[a] = self.x[b], self.y[b]
        self.x[b], self.y[b] = xa, ya
        self.moves["swap"] = self.moves.get("swap", 0) + len(t)
        return len(t)

    def global_move(self, rows_around: int = 1) -> int:
        """Move independent cells into a free gap near their optimal point (rows around the
        optimal y), one cell per gap, when that lowers the HPWL."""
        nl = self.nl
        seg = self.seg
        order, sid, left, right, rank = self._rows()
        xs = self.x[self.cells[order]]
        # gaps: before every cell, after the last cell of a segment, and empty segments
        last = np.r_[sid[1:] != sid[:-1], True] if len(sid) else np.zeros(0, bool)
        gl = np.concatenate([left, (xs + self.w[order])[last]])
        gr = np.concatenate([xs, seg.xh[sid[last]]])
        gs = np.concatenate([sid, sid[last]])
        empty = np.setdiff1d(np.arange(len(seg.xl)), sid)
        gl = np.concatenate([gl, seg.xl[empty]])
        gr = np.concatenate([gr, seg.xh[empty]])
        gs = np.concatenate([gs, empty])
        keep = gr - gl > 1e-9
        gl, gr, gs = gl[keep], gr[keep], gs[keep]
        gy = seg.y[gs]
        go = np.lexsort((gl, gy))
        gl, gr, gs, gy = gl[go], gr[go], gs[go], gy[go]
        gkey = gy * 1e7 + gl
        sel = self._independent_cells()
        if len(sel) == 0 or len(gl) == 0:
            return 0
        node = self.cells[sel]
        moving = np.zeros(nl.n_nodes, bool)
        moving[node] = True
        lox, hix, loy, hiy = nl.others_bbox(self.x, self.y, moving)
        okx, tx = self._median(sel, lox, hix, nl.pair_xmin, nl.pair_xmax)
        oky, ty = self._median(sel, loy, hiy, nl.pair_ymin, nl.pair_ymax)
        ok = okx & oky
        sel, node, tx, ty = sel[ok], node[ok], tx[ok], ty[ok]
        if len(sel) == 0:
            return 0
        ry = np.unique(seg.y)
        rh = float(np.median(np.diff(ry))) if len(ry) > 1 else 1.0
        ri = np.clip(np.round((ty - ry[0]) / rh).astype(np.int64), 0, len(ry) - 1)
        offs = np.arange(-rows_around, rows_around + 1)
        cand_r = np.clip(ri[:, None] + offs[None, :], 0, len(ry) - 1)
        cy = ry[cand_r]  # (n, R)
        k0 = np.searchsorted(gkey, (cy * 1e7 + tx[:, None]), side="right") - 1
        cands = np.concatenate([k0, k0 + 1, k0 - 1], 1)
        cands = np.clip(cands, 0, len(gl) - 1)
        cyy = np.concatenate([cy, cy, cy], 1)
        w = self.w[sel][:, None]
        cgl, cgr = gl[cands], gr[cands]
        site = seg.site[gs[cands]]
        x0s = seg.xl[gs[cands]]
        nx = np.clip(tx[:, None], cgl, cgr - w)
        nx = x0s + np.round((nx - x0s) / site) * site
        nx = np.clip(nx, cgl, cgr - w)
        valid = (gy[cands] == cyy) & (cgr - cgl >= w - 1e-9)
        ny = gy[cands]
        cost = self._pair_cost(sel, nx, ny, lox, hix, loy, hiy)
        cur = self._pair_cost(sel, self.x[node][:, None], self.y[node][:, None], lox, hix, loy, hiy)[:, 0]
        cost = np.where(valid, cost, np.inf)
        b = np.argmin(cost, 1)
        ar = np.arange(len(sel))
        gain = cur - cost[ar, b]
        take = gain > 1e-9
        if not take.any():
            return 0
        t = np.flatnonzero(take)
        gap = cands[t, b[t]]
        o = np.lexsort((-gain[t], gap))
        first = np.r_[True, gap[o][1:] != gap[o][:-1]]
        t = t[o][first]
        self.x[node[t]] = nx[t, b[t]]
        self.y[node[t]] = ny[t, b[t]]
        self.moves["global"] = self.moves.get("global", 0) + len(t)
        return len(t)

    def _pair_gain_x(self, cells_sel, old_x, new_x, lox, hix) -> np.ndarray:
        """HPWL gain in x of moving each selected cell from old_x to new_x (others fixed)."""
        nl = self.nl
        if self.kernels == "numba":
            from flow.placer.kernels import gain_x

            gain = np.empty(len(cells_sel))
            gain_x(np.asarray(cells_sel, np.int64), np.asarray(old_x, float), np.asarray(new_x, float), lox, hix,
                   nl.pair_xmin, nl.pair_xmax, nl.pair_start, nl.pair_net, nl.pair_w, gain)
            return gain
        pos = np.full(len(self.cells), -1, np.int64)
        pos[cells_sel] = np.arange(len(cells_sel))
        pk = pos[nl.pair_cell] >= 0
        j = pos[nl.pair_cell[pk]]
        pn = nl.pair_net[pk]
        lo, hi = lox[pn], hix[pn]
        omin, omax, pw = nl.pair_xmin[pk], nl.pair_xmax[pk], nl.pair_w[pk]
        before = _span(lo, hi, old_x[j] + omin, old_x[j] + omax) * pw
        after = _span(lo, hi, new_x[j] + omin, new_x[j] + omax) * pw
        return np.bincount(j, weights=before - after, minlength=len(cells_sel))

    def reorder(self, window: int = 3) -> int:
        """Try every permutation of `window` consecutive cells of a segment (gaps kept in place)."""
        import itertools

        nl = self.nl
        perms = np.array(list(itertools.permutations(range(window))))
        if self.kernels == "numba":
            return self._reorder_numba(window, perms)
        total = 0
        for phase in range(window):
            order, sid, left, right, rank = self._rows()
            # windows: consecutive cells of a segment starting at rank = phase mod window
            wid_rank = (rank - phase) // window
            valid = rank >= phase
            sidw = np.where(valid, sid, -1)
            key = sidw * (len(order) + 1) + wid_rank
            _, win, counts = np.unique(key, return_inverse=True, return_counts=True)
            full = (counts[win] == window) & valid
            if not full.any():
                continue
            wids = np.unique(win[full])
            remap = np.full(win.max() + 1, -1, np.int64)
            remap[wids] = np.arange(len(wids))
            wslot = np.where(full, remap[win], -1)
            g = np.full(nl.n_nodes, -1, np.int64)
            g[self.cells[order]] = wslot
            selw = nl.independent(g, len(wids), self.rng)
            inw = (wslot >= 0) & selw[np.maximum(wslot, 0)]
            mem = order[inw]  # cells in selected windows, grouped by window, x-sorted
            if len(mem) == 0:
                continue
            nwin = len(mem) // window
            mem = mem.reshape(nwin, window)
            xs = self.x[self.cells[mem]]
            ws = self.w[mem]
            gaps = xs[:, 1:] - (xs[:, :-1] + ws[:, :-1])  # kept in place
            start = xs[:, 0]
            # new x of each member for each permutation: (nwin, nperm, window)
            pw_ = ws[:, perms]  # widths in permuted order
            cum = np.concatenate([np.zeros((nwin, len(perms), 1)), np.cumsum(pw_[:, :, :-1], 2)], 2)
            cg = np.concatenate([np.zeros((nwin, 1)), np.cumsum(gaps, 1)], 1)
            slot_x = start[:, None, None] + cum + cg[:, None, :]
            newx = np.empty_like(slot_x)
            idx_w = np.arange(nwin)[:, None, None]
            idx_p = np.arange(len(perms))[None, :, None]
            newx[idx_w, idx_p, perms[None, :, :]] = slot_x
            moving = np.zeros(nl.n_nodes, bool)
            moving[self.cells[mem.ravel()]] = True
            lox, hix, _, _ = nl.others_bbox(self.x, self.y, moving)
            # pairs of member cells, grouped by (window, net)
            cpos = np.full(len(self.cells), -1, np.int64)
            cpos[mem.ravel()] = np.arange(mem.size)
            pk = cpos[nl.pair_cell] >= 0
            m = cpos[nl.pair_cell[pk]]
            wi, k = m // window, m % window
            pn = nl.pair_net[pk]
            o = np.lexsort((pn, wi))
            wi, k, pn = wi[o], k[o], pn[o]
            omin, omax, pwt = nl.pair_xmin[pk][o], nl.pair_xmax[pk][o], nl.pair_w[pk][o]
            px = newx[wi, :, k]  # (pairs, nperm)
            vmin = px + omin[:, None]
            vmax = px + omax[:, None]
            gfirst = np.flatnonzero(np.r_[True, (wi[1:] != wi[:-1]) | (pn[1:] != pn[:-1])])
            gmin = np.minimum.reduceat(vmin, gfirst, axis=0)
            gmax = np.maximum.reduceat(vmax, gfirst, axis=0)
            gn, gw = pn[gfirst], wi[gfirst]
            span = _span(lox[gn][:, None], hix[gn][:, None], gmin, gmax) * pwt[gfirst][:, None]
            cost = _tie_units(_sum_rows(gw, span, nwin))
            bestp = np.argmin(cost, 1)
            gain = cost[:, 0] - cost[np.arange(nwin), bestp]  # perms[0] is the identity
            take = (gain > 1e-9) & (bestp != 0)
            if take.any():
                tw = np.flatnonzero(take)
                nx = newx[tw, bestp[tw], :]
                self.x[self.cells[mem[tw]]] = nx
                total += int(take.sum())
        self.moves["reorder"] += total
        return total

    def reorder_seq(self, window: int) -> int:
        """Every window of `window` consecutive cells of a segment (every window // 2 cells), one after
        the other, takes its cells' best order, gaps kept in place (flow.placer.kernels.reorder_seq;
        the same Python function uncompiled without numba)."""
        import itertools

        from flow.placer import kernels as K

        perms = np.array(list(itertools.permutations(range(window))), np.int64)
        order, s_sorted, _, _, _ = self._rows()
        nl = self.nl
        fn = K.reorder_seq if K.reorder_seq is not None else K._reorder_seq
        moving = np.zeros(nl.n_nodes, np.bool_)
        total = fn(order.astype(np.int64), s_sorted.astype(np.int64), perms, max(1, window // 2), self.x,
                   self.cells, self.w, nl.pair_start, nl.pair_net, nl.pair_xmin, nl.pair_xmax, nl.pair_w,
                   nl.start, nl.node, nl.ax, moving, EXTENT_CACHE_PINS)
        self.moves["reorder"] += int(total)
        return int(total)

    def _reorder_numba(self, window: int, perms: np.ndarray) -> int:
        """`reorder` by flow.placer.kernels: windows, their independent sets and the permutations' costs
        and moves in kernels (no (pairs x permutations) temporaries)."""
        from flow.placer.kernels import reorder, windows

        nl = self.nl
        total = 0
        for phase in range(window):
            order, sid, _, _, rank = self._rows()
            wslot = np.empty(len(order), np.int64)
            nwin = windows(sid, rank, phase, window, wslot)
            if nwin == 0:
                continue
            g = np.full(nl.n_nodes, -1, np.int64)
            g[self.cells[order]] = wslot
            selw = nl.independent(g, nwin, self.rng)
            mem = order[(wslot >= 0) & selw[np.maximum(wslot, 0)]]
            if len(mem) == 0:
                continue
            mem = mem.reshape(-1, window)
            moving = np.zeros(nl.n_nodes, bool)
            moving[self.cells[mem.ravel()]] = True
            lox, hix, _, _ = nl.others_bbox(self.x, self.y, moving)
            total += reorder(mem, perms, self.x, self.cells, self.w, nl.pair_start, nl.pair_net, nl.pair_xmin,
                             nl.pair_xmax, nl.pair_w, lox, hix, 1e-9)
        self.moves["reorder"] += total
        return total

    def ism(self, size: int = 64) -> int:
        """Independent-set matching (ABCDPlace's): groups of `size` net-disjoint cells of one height near
        each other trade places by an optimal assignment (scipy). A member's place is its slot's space
        (from the slot cell's x, or its segment's start for a segment's first cell, to the next cell or
        the segment's end): a cell fits when its width does, at the slot's x pushed left as needed, so
        cells of different widths trade too (multi-row cells only with cells of their own width)."""
        sel = self._independent_cells()
        if len(sel) < 2:
            return 0
        sel, cstart, clen, first_of, length = self._ism_chunks(sel, size)
        order, _, left, right, rank = self._rows()
        at = np.empty(len(self.cells), np.int64)
        at[order] = np.arange(len(order))
        t = at[sel]
        node = self.cells[sel]
        xs, ys = self.x[node], self.y[node]
        space = np.where(rank[t] == 0, left[t], xs), right[t]
        site, multi = self._ism_kind(sel)
        cost = _tie_units(self._ism_costs(sel, node, xs, ys, space, site, multi, first_of, length, size))
        newx, newy = xs.copy(), ys.copy()
        moved = 0
        gain = 0.0  # exact: the members' nets are disjoint
        for c0, ln in zip(cstart.tolist(), clen.tolist(), strict=True):
            if ln < 2:
                continue
            k = slice(c0, c0 + ln)
            w = self.w[sel[k]]
            tx, fits = _slot_x(xs[k][None, :], space[0][k][None, :], space[1][k][None, :], w[:, None], site,
                               multi[k][:, None], w[None, :])
            cm = np.where(fits, cost[k, :ln], _NO_FIT)
            r, c = linear_sum_assignment(cm)
            saved = np.trace(cm) - cm[r, c].sum()
            if saved > 1e-9:
                newx[c0 + r] = tx[r, c]
                newy[c0 + r] = ys[c0 + c]
                moved += int((c != r).sum())
                gain += float(saved) * 1e-6  # costs are in millionths (_tie_units)
        self.x[node] = newx
        self.y[node] = newy
        self.moves["ism"] += moved
        self.ism_gain += gain
        return moved

    def _ism_chunks(self, sel: np.ndarray, size: int):
        """The independent cells `sel` in spatial order (coarse grid cells in boustrophedon order) by height
        class, cut into chunks of `size`: (sel reordered, chunk starts, chunk lengths, each member's chunk
        start, each member's chunk length)."""
        xs, ys = self.x[self.cells[sel]], self.y[self.cells[sel]]
        gs = float(np.median(self.h)) * 8.0
        gx = np.floor(xs / gs).astype(np.int64)
        gy = np.floor(ys / gs).astype(np.int64)
        gx = np.where(gy % 2 == 0, gx, -gx)
        sel = sel[np.lexsort((xs, gx, gy, self.h[sel]))]
        hkey = self.h[sel]
        brk = np.flatnonzero(np.r_[True, hkey[1:] != hkey[:-1]])
        rank = np.arange(len(sel)) - np.repeat(brk, np.diff(np.r_[brk, len(sel)]))
        chunk = np.cumsum(np.r_[True, (hkey[1:] != hkey[:-1]) | (rank[1:] % size == 0)]) - 1
        cstart = np.flatnonzero(np.r_[True, chunk[1:] != chunk[:-1]])
        clen = np.diff(np.r_[cstart, len(sel)])
        return sel, cstart, clen, cstart[chunk], clen[chunk]

    def _ism_kind(self, sel: np.ndarray) -> tuple[float, np.ndarray]:
        """The site width ISM snaps to and which members of `sel` are multi-row cells."""
        site = float(self.seg.site.min()) if len(self.seg.site) else 1.0
        multi = self.h[sel] > (self.seg.height.min() if len(self.seg.height) else np.inf) + 1e-9
        return site, multi

    def _ism_costs(self, sel, node, xs, ys, space, site, multi, first_of, length, size):
        """cost[i, j]: the weighted HPWL of member i's nets with i at slot j of its chunk (its x by
        `_slot_x`; slots past the chunk: its first), the slot's y."""
        nl = self.nl
        moving = np.zeros(nl.n_nodes, bool)
        moving[node] = True
        lox, hix, loy, hiy = nl.others_bbox(self.x, self.y, moving)
        cpos = np.full(len(self.cells), -1, np.int64)
        cpos[sel] = np.arange(len(sel))
        pk = cpos[nl.pair_cell] >= 0
        m = cpos[nl.pair_cell[pk]]
        pn = nl.pair_net[pk]
        pw = nl.pair_w[pk]
        w = self.w[sel]
        if self.kernels == "numba":
            from flow.placer.kernels import ism_cost

            cost = np.zeros((len(sel), size))
            ism_cost(m, pn, pw, lox, hix, loy, hiy, nl.pair_xmin[pk], nl.pair_xmax[pk], nl.pair_ymin[pk],
                     nl.pair_ymax[pk], first_of[m], length[m], xs, ys, space[0], space[1], w, multi, site, cost)
            return cost
        jpos = np.arange(size)
        cand = first_of[:, None] + np.where(jpos[None, :] < length[:, None], jpos[None, :], 0)
        tx, _ = _slot_x(xs[cand], space[0][cand], space[1][cand], w[:, None], site, multi[:, None],
                        w[cand])
        cx, cy = tx[m], ys[cand[m]]
        span = (_span(lox[pn][:, None], hix[pn][:, None], cx + nl.pair_xmin[pk][:, None],
                      cx + nl.pair_xmax[pk][:, None])
                + _span(loy[pn][:, None], hiy[pn][:, None], cy + nl.pair_ymin[pk][:, None],
                        cy + nl.pair_ymax[pk][:, None])) * pw[:, None]
        return _sum_rows(m, span, len(sel))

    def placement(self) -> Placement:
        q = self.p.copy()
        q.x, q.y = self.x.copy(), self.y.copy()
        return q


def _round(dp: DetailedPlacer, ism_passes: int, p: PlacerParams) -> float:
    """One round of every move (`p`'s pass counts; `ism_passes` ISM passes); returns what they saved."""
    for _ in range(p.dp_swap_passes):
        dp.global_move()
        dp.global_swap()
    g_ism = dp.ism_gain
    for _ in range(ism_passes):
        dp.ism(p.dp_ism_size)
    for _ in range(p.dp_reorder_passes):
        if p.dp_reorder_window:
            dp.reorder_seq(p.dp_reorder_window)
        else:
            dp.reorder(3)
    for _ in range(p.dp_shift_passes):
        dp.shift()
    return dp.ism_gain - g_ism


def detailed_place(design: Design, placement: Placement, cells: np.ndarray, params: PlacerParams | None = None, *,
                   rounds: int | None = None, seed: int = 0, logf=None,
                   progress: bool = False) -> tuple[Placement, DPStats]:
    """Improve the HPWL of a legal placement of `cells` without breaking legality, with the `dp_*` settings
    and `kernels` of `params` (default PlacerParams(); `rounds` overrides `dp_rounds`; kernels auto: numba
    from AUTO_NUMBA_DP_CELLS cells, the same moves either way). A round whose ISM saved under
    `dp_ism_min_share` of what the whole round saved is followed by one ISM pass, not `dp_ism_passes`."""
    from flow.placer.wirelength import AUTO_NUMBA_DP_CELLS, check_kernel

    p = params or PlacerParams()
    rounds = p.dp_rounds if rounds is None else rounds
    t0 = time.perf_counter()
    dp = DetailedPlacer(design, placement, cells, seed, check_kernel(p.kernels, "cpu", len(cells), AUTO_NUMBA_DP_CELLS))
    h0 = dp.nl.hpwl(dp.x, dp.y)
    cur = h0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=rounds, desc="detailed place", unit="round", leave=False)
    ism_now = p.dp_ism_passes
    for r in range(rounds):
        g_ism = _round(dp, ism_now, p)
        new = dp.nl.hpwl(dp.x, dp.y)
        if logf:
            logf.write(f"DP round {r + 1}: HPWL {new:.6g} ({(new - h0) / h0 * 100:+.2f}%) moves {dp.moves}; "
                       f"{ism_now} ISM passes saved {g_ism:.6g} of {cur - new:.6g}\n")
        # a pass of ISM costs about as much as all the round's other moves on a 210k-cell design: when the
        # round's ISM saved under `dp_ism_min_share` of what the round did, the next round makes one ISM pass
        ism_now = p.dp_ism_passes if g_ism >= p.dp_ism_min_share * (cur - new) else min(1, p.dp_ism_passes)
        if bar is not None:
            bar.update(1)
        if cur - new < 2e-4 * cur:
            cur = new
            break
        cur = new
    if bar is not None:
        bar.close()
    return dp.placement(), DPStats(h0, cur, dict(dp.moves), time.perf_counter() - t0)
