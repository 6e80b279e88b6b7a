"""Detailed placement on a legal placement: global moves and swaps, independent-set matching, row-local
reordering and single-cell shifting. Every move keeps legality (same-size swaps, permutations inside a window
with its gaps kept, shifts between the neighbours) and is taken only when its exact HPWL gain is positive.
Moves of one pass touch pairwise net-disjoint cells (Luby independent sets), so the gains of a pass add up
exactly. The moves are numpy here; what they compute runs on the cell operators of one backend
(flow.placer.ops: numba or numpy, the same moves), picked once by `detailed_place`; one scipy assignment
per matching group.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from flow.design import Design, Placement
from flow.placer.ops.backend import cell_ops, pick_backend
from flow.placer.ops.cellnets import CellNets
from flow.placer.ops.ism import NO_FIT, slot_x, tie_units
from flow.placer.ops.net_bbox import Box
from flow.placer.ops.reorder import reorder as reorder_windows
from flow.placer.ops.rows import RowMemo, Rows
from flow.placer.ops.segments import row_segments
from flow.placer.params import PlacerParams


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
    move_seconds: dict  # wall seconds of each kind of move (global move and swap, ism, reorder, shift)


class DetailedPlacer:
    """Holds the positions and the row structure of a legal placement of `cells`."""

    def __init__(self, design: Design, placement: Placement, cells: np.ndarray, seed: int = 0,
                 backend: str = "numpy"):
        self.ops = cell_ops(backend)  # the operators' backend (flow.placer.ops.backend.pick_backend)
        self.d = design
        self.p = placement
        self.cells = np.asarray(cells, np.int64)
        self.x = placement.x.astype(float).copy()
        self.y = placement.y.astype(float).copy()
        self.w = design.width[self.cells].astype(float)
        self.h = design.height[self.cells].astype(float)
        self.nl = CellNets(design, placement, self.cells)
        self.rng = np.random.default_rng(seed)
        is_cell = np.zeros(design.num_nodes, bool)
        is_cell[self.cells] = True
        wa, ha = design.oriented_size(placement.orient)
        self.seg = row_segments(design, placement, ~is_cell & ~design.terminal_ni & (wa * ha > 0))
        self.moves = {"ism": 0, "reorder": 0, "shift": 0}
        self.seconds = {"move_swap": 0.0, "ism": 0.0, "reorder": 0.0, "shift": 0.0}  # wall time of each move
        self.ism_gain = 0.0  # the weighted HPWL the ISM passes saved so far
        self._memo = RowMemo(len(self.cells))  # the last `_rows` order (numba: the next one's start)

    # ----- operators -------------------------------------------------------------------------
    def hpwl(self) -> float:
        """The weighted HPWL of the cells' nets now."""
        return self.ops.hpwl(self.nl, self.x, self.y)

    def _bbox(self, moving: np.ndarray) -> Box:
        """Per net bbox of the pins NOT on the `moving` nodes (+inf/-inf when none)."""
        return self.ops.others_bbox(self.nl, self.x, self.y, moving)

    def _independent(self, group_of_node: np.ndarray, n_groups: int, rounds: int = 3) -> np.ndarray:
        """Luby's independent set of the groups (>= 0 in `group_of_node`) at random priorities; a bool mask."""
        prio = self.rng.permutation(n_groups).astype(np.int64)
        return self.ops.independent(self.nl, group_of_node, n_groups, prio, rounds)

    # ----- row structure ----------------------------------------------------------------------
    def _rows(self) -> Rows:
        """Cells sorted by (segment, x); segment of each; left/right bounds of each cell; rank in the segment."""
        return self.ops.rows(self.x[self.cells], self.y[self.cells], self.w, self.seg, self._memo)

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
            sel = cand[self._independent(g, len(cand))]
            if len(sel) == 0:
                continue
            lb = np.empty(len(self.cells))
            rb = np.empty(len(self.cells))
            lb[order], rb[order] = left, right
            moving = np.zeros(nl.n_nodes, bool)
            moving[self.cells[sel]] = True
            lox, hix, _, _ = self._bbox(moving)
            ok, target = self.ops.median(nl, sel, lox, hix, nl.pair_xmin, nl.pair_xmax)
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
            gain = self.ops.gain_x(nl, sel_ok, self.x[node], nx, lox, hix)
            take = gain > 1e-9
            self.x[node[take]] = nx[take]
            total += int(take.sum())
        self.moves["shift"] += total
        return total

    def _independent_cells(self) -> np.ndarray:
        """Indices (into self.cells) of a random set of cells that share no net."""
        n = len(self.cells)
        g = np.full(self.nl.n_nodes, -1, np.int64)
        g[self.cells] = np.arange(n)
        return np.flatnonzero(self._independent(g, n))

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
        lox, hix, loy, hiy = self._bbox(moving)
        okx, tx = self.ops.median(nl, sel, lox, hix, nl.pair_xmin, nl.pair_xmax)
        oky, ty = self.ops.median(nl, sel, loy, hiy, nl.pair_ymin, nl.pair_ymax)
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
        box = (lox, hix, loy, hiy)
        cost_at = self.ops.cost_at
        before = cost_at(nl, si, xs[ci], ys[ci], *box) + cost_at(nl, sj, xs[cj], ys[cj], *box)
        after = cost_at(nl, si, xs[cj], ys[cj], *box) + cost_at(nl, sj, xs[ci], ys[ci], *box)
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
        lox, hix, loy, hiy = self._bbox(moving)
        okx, tx = self.ops.median(nl, sel, lox, hix, nl.pair_xmin, nl.pair_xmax)
        oky, ty = self.ops.median(nl, sel, loy, hiy, nl.pair_ymin, nl.pair_ymax)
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
        cost = self.ops.pair_cost(nl, sel, nx, ny, lox, hix, loy, hiy)
        cur = self.ops.pair_cost(nl, sel, self.x[node][:, None], self.y[node][:, None], lox, hix, loy, hiy)[:, 0]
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

    def reorder(self, window: int = 3) -> int:
        """Every window of `window` consecutive cells of a segment (every window // 2 cells), one after the
        other along it, takes its cells' best order, gaps kept in place; rows in phases, the segments of a
        phase on the threads (flow.placer.ops.reorder)."""
        order, s_sorted, _, _, _ = self._rows()
        total = reorder_windows(self.nl, order, s_sorted, window, self.x, self.cells, self.w,
                                self.seg.row.astype(np.int64))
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
        cost = tie_units(self._ism_costs(sel, node, xs, ys, space, site, multi, first_of, length, size))
        newx, newy = xs.copy(), ys.copy()
        moved = 0
        gain = 0.0  # exact: the members' nets are disjoint
        for c0, ln in zip(cstart.tolist(), clen.tolist(), strict=True):
            if ln < 2:
                continue
            k = slice(c0, c0 + ln)
            w = self.w[sel[k]]
            tx, fits = slot_x(xs[k][None, :], space[0][k][None, :], space[1][k][None, :], w[:, None], site,
                               multi[k][:, None], w[None, :])
            cm = np.where(fits, cost[k, :ln], NO_FIT)
            r, c = linear_sum_assignment(cm)
            saved = np.trace(cm) - cm[r, c].sum()
            if saved > 1e-9:
                newx[c0 + r] = tx[r, c]
                newy[c0 + r] = ys[c0 + c]
                moved += int((c != r).sum())
                gain += float(saved) * 1e-6  # costs are in millionths (tie_units)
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
        """cost[i, j]: the weighted HPWL of member i's nets with i at slot j of its chunk
        (flow.placer.ops.ism)."""
        moving = np.zeros(self.nl.n_nodes, bool)
        moving[node] = True
        return self.ops.ism_cost(self.nl, sel, self._bbox(moving), xs, ys, space, self.w[sel], site, multi,
                                 first_of, length, size)

    def placement(self) -> Placement:
        q = self.p.copy()
        q.x, q.y = self.x.copy(), self.y.copy()
        return q


def _timed(dp: DetailedPlacer, key: str, passes: int, *moves) -> None:
    """`passes` times each of `moves` (callables), their wall time added to dp.seconds[key]."""
    t0 = time.perf_counter()
    for _ in range(passes):
        for move in moves:
            move()
    dp.seconds[key] += time.perf_counter() - t0


def _round(dp: DetailedPlacer, ism_passes: int, p: PlacerParams) -> float:
    """One round of every move (`p`'s pass counts; `ism_passes` ISM passes); returns what they saved."""
    _timed(dp, "move_swap", p.dp_swap_passes, dp.global_move, dp.global_swap)
    g_ism = dp.ism_gain
    _timed(dp, "ism", ism_passes, lambda: dp.ism(p.dp_ism_size))
    _timed(dp, "reorder", p.dp_reorder_passes, lambda: dp.reorder(p.dp_reorder_window))
    _timed(dp, "shift", p.dp_shift_passes, dp.shift)
    return dp.ism_gain - g_ism


def detailed_place(design: Design, placement: Placement, cells: np.ndarray, params: PlacerParams | None = None, *,
                   rounds: int | None = None, seed: int = 0, logf=None,
                   progress: bool = False) -> tuple[Placement, DPStats]:
    """Improve the HPWL of a legal placement of `cells` without breaking legality, with the `dp_*` settings
    and `kernels` of `params` (default PlacerParams(); `rounds` overrides `dp_rounds`; kernels auto: numba
    from AUTO_NUMBA_DP_CELLS cells, the same moves either way). A round whose ISM saved under
    `dp_ism_min_share` of what the whole round saved is followed by one ISM pass, not `dp_ism_passes`. A round
    that ends with a higher HPWL is undone and ends the rounds: the result is never above the input's HPWL."""
    p = params or PlacerParams()
    rounds = p.dp_rounds if rounds is None else rounds
    t0 = time.perf_counter()
    dp = DetailedPlacer(design, placement, cells, seed, pick_backend(p.kernels, len(cells), stage="cells"))
    h0 = dp.hpwl()
    cur = h0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=rounds, desc="detailed place", unit="round", leave=False)
    ism_now = p.dp_ism_passes
    for r in range(rounds):
        before = dp.x.copy(), dp.y.copy(), dict(dp.moves), dp.ism_gain
        g_ism = _round(dp, ism_now, p)
        new = dp.hpwl()
        if new > cur:  # the reorder's rows of one phase see each other as the phase began: a round may lose
            dp.x, dp.y, dp.moves, dp.ism_gain = before  # what its exact moves gained; it is undone
            if logf:
                logf.write(f"DP round {r + 1}: HPWL {new:.6g} above {cur:.6g}, undone\n")
            break
        if logf:
            logf.write(f"DP round {r + 1}: HPWL {new:.6g} ({(new - h0) / h0 * 100:+.2f}%) moves {dp.moves}; "
                       f"{ism_now} ISM passes saved {g_ism:.6g} of {cur - new:.6g}\n")
        # a pass of ISM costs about as much as all the round's other moves on a 210k-cell design: when the
        # round's ISM saved under `dp_ism_min_share` of what the round did, the next round makes one ISM pass
        ism_now = p.dp_ism_passes if g_ism >= p.dp_ism_min_share * (cur - new) else min(1, p.dp_ism_passes)
        if bar is not None:
            bar.update(1)
        if cur - new < p.dp_min_gain * cur:
            cur = new
            break
        cur = new
    if bar is not None:
        bar.close()
    if logf:
        logf.write("DP seconds by move: " + ", ".join(f"{k} {v:.2f}" for k, v in dp.seconds.items()) + "\n")
    return dp.placement(), DPStats(h0, cur, dict(dp.moves), time.perf_counter() - t0, dict(dp.seconds))
