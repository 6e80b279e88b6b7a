"""`legalize_macros`: remove every macro-macro overlap with small displacement, exactly.

1. Targets: the input positions, clamped into the core and snapped to the site/row grid.
2. Constraint-graph LP (rounds): every pair that overlaps gets a left-of / below constraint chosen
   from the geometry, every macro-obstacle overlap a side; the L1-displacement LP is re-solved until
   the solution has no overlap (constraints accumulate; few rounds in practice).
3. Fallback for whatever still overlaps (LP infeasible, round limit): keep a non-overlapping
   subset, re-place the rest one by one (largest first) on the nearest free grid spot; then LP
   rounds whose directions are read off that legal placement.
4. Small sets (at most SMALL macros): a local search over the separation directions (from the LP
   rounds' clean solution, or from the fallback's legal one), then a branch and bound over the
   separation of overlapping pairs from that incumbent; both bounded by a number of LP solves.
5. Verify: inside the core, on the grid, no overlap with any macro or obstacle; else PlacementError.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from flow.design import Design, Placement
from flow.errors import PlacementError
from flow.macrolegal.geometry import EPS, Grid, grid_of, overlap_pairs
from flow.macrolegal.greedy import nearest_free
from flow.macrolegal.lp import Problem, bounds_of, obstacle_sides, pair_directions, solve
from flow.macrolegal.raster import Raster

log = logging.getLogger(__name__)

MAX_ROUNDS = 12
DENSE = 8  # more overlapping pairs per macro than this: skip the overlap-geometry LP
SMALL = 20  # at most this many macros: search over the separation directions
SEARCH_TRIALS = 200  # direction changes the local search may try (each up to 5 LP solves)
BB_BUDGET = 500  # LP solves the branch and bound may spend


@dataclass
class MacroLegalization:
    """The legalized placement and how far the macros moved (core units)."""

    placement: Placement
    displacement_total: float
    displacement_max: float
    moved: int
    seconds: float

    def to_dict(self) -> dict:
        return {
            "displacement_total": self.displacement_total,
            "displacement_max": self.displacement_max,
            "moved": self.moved,
            "seconds": self.seconds,
        }


def obstacles_of(design: Design, placement: Placement, movable: np.ndarray) -> np.ndarray:
    """Nodes that block the movable macros: every other macro, and fixed objects of positive area
    that reach into the core (terminal_NI nodes do not block)."""
    d = design.with_placement(placement)
    w, h = d.oriented_size()
    xl, yl, xh, yh = d.core
    x, y = placement.x, placement.y
    in_core = (x < xh - EPS) & (x + w > xl + EPS) & (y < yh - EPS) & (y + h > yl + EPS)
    fixed = (d.fixed & ~d.terminal_ni & (w * h > 0) & in_core) | d.macro_mask
    return fixed & ~movable


def _check_input(design: Design, placement: Placement, idx: np.ndarray, w: np.ndarray, h: np.ndarray, g: Grid) -> None:
    names = design.node_names
    bad = ~(np.isfinite(placement.x[idx]) & np.isfinite(placement.y[idx]))
    if bad.any():
        raise PlacementError(f"macro {names[idx[bad][0]]!r} has a NaN/inf position ({int(bad.sum())} such nodes)")
    too_wide = (g.max_ix(w) < 0) | (g.max_iy(h) < 0)
    if too_wide.any():
        k = np.flatnonzero(too_wide)[0]
        raise PlacementError(
            f"macro {names[idx[k]]!r} ({w[k]:g} x {h[k]:g}) does not fit in the core "
            f"({g.xh - g.x0:g} x {g.yh - g.y0:g})"
        )


def legalize_macros(design: Design, placement: Placement, movable: np.ndarray | None = None) -> MacroLegalization:
    """Legalize the `movable` macros (default: the design's movable macros) around the obstacles."""
    t0 = time.perf_counter()
    d = design.with_placement(placement)
    n = d.num_nodes
    movable = (d.macro_mask & d.movable) if movable is None else np.asarray(movable, dtype=bool)
    if movable.shape != (n,):
        raise PlacementError(f"movable mask has shape {movable.shape}, expected ({n},)")
    g = grid_of(d)
    W, H = d.oriented_size()
    idx = np.flatnonzero(movable)
    obs = np.flatnonzero(obstacles_of(d, placement, movable))
    out = placement.copy()
    if len(idx) == 0:
        return MacroLegalization(out, 0.0, 0.0, 0, time.perf_counter() - t0)
    w, h = W[idx], H[idx]
    _check_input(d, placement, idx, w, h, g)
    ox, oy, ow, oh = placement.x[obs], placement.y[obs], W[obs], H[obs]
    if not (np.isfinite(ox).all() and np.isfinite(oy).all()):
        raise PlacementError(f"obstacle {d.node_names[obs[~np.isfinite(ox + oy)][0]]!r} has a NaN/inf position")
    _check_capacity(d, g, w, h, ox, oy, ow, oh)
    _check_obstacles(d, obs, ox, oy, ow, oh)

    tx = np.clip(np.round(g.to_ix(placement.x[idx])), 0, g.max_ix(w))
    ty = np.clip(np.round(g.to_iy(placement.y[idx])), 0, g.max_iy(h))
    prob = Problem(g, w, h, tx, ty, ox, oy, ow, oh)
    n_pairs = len(_pairs(prob, tx, ty)[0])
    if n_pairs > DENSE * prob.m:  # stacked targets: an all-pairs LP is slow and mostly infeasible
        ix, iy, rounds = tx.copy(), ty.copy(), 0
    else:
        ix, iy, rounds = _lp_rounds(prob)
    bad = _conflicts(prob, ix, iy)
    if bad.any():
        log.info("macro legalizer: %d macros still overlap after %d LP rounds; greedy fallback", int(bad.sum()), rounds)
        rx, ry = _greedy_repair(d, idx, prob, ix, iy, bad)
        ix, iy = _refine(prob, rx, ry)
        if prob.m <= SMALL:
            ix, iy = _search_from_legal(prob, ix, iy)
    if prob.m <= SMALL:
        ix, iy = _branch_and_bound(prob, ix, iy)
    x, y = g.from_ix(ix), g.from_iy(iy)
    _verify(d, idx, prob, x, y)
    out.x[idx], out.y[idx] = x, y
    disp = np.abs(x - placement.x[idx]) + np.abs(y - placement.y[idx])
    res = MacroLegalization(
        out, float(disp.sum()), float(disp.max()), int((disp > EPS).sum()), time.perf_counter() - t0
    )
    log.info(
        "macro legalizer: %d macros, %d moved, displacement total %.6g max %.6g, %.2f s",
        len(idx), res.moved, res.displacement_total, res.displacement_max, res.seconds,
    )
    return res


def _check_capacity(d: Design, g: Grid, w, h, ox, oy, ow, oh) -> None:
    core = (g.xh - g.x0) * (g.yh - g.y0)
    cw = np.clip(np.minimum(ox + ow, g.xh) - np.maximum(ox, g.x0), 0, None)
    chh = np.clip(np.minimum(oy + oh, g.yh) - np.maximum(oy, g.y0), 0, None)
    need = float((np.ceil(w / g.sx - EPS) * g.sx * np.ceil(h / g.sy - EPS) * g.sy).sum())
    blocked = float((cw * chh).sum())
    if need + blocked > core * (1 + 1e-9):
        raise PlacementError(
            f"{d.name}: movable macro area {need:.6g} (on the grid) plus obstacle area {blocked:.6g} "
            f"exceeds the core area {core:.6g}; no legal macro placement exists"
        )


def _check_obstacles(d: Design, obs: np.ndarray, ox, oy, ow, oh) -> None:
    i, j = overlap_pairs(ox, oy, ow, oh)
    macro = d.macro_mask[obs]
    sel = macro[i] & macro[j]
    if sel.any():
        a, b = obs[i[sel][0]], obs[j[sel][0]]
        raise PlacementError(
            f"fixed macros {d.node_names[a]!r} and {d.node_names[b]!r} overlap ({int(sel.sum())} such pairs); "
            "the legalizer cannot move fixed macros"
        )


def _all_rects(p: Problem, ix: np.ndarray, iy: np.ndarray):
    g = p.grid
    x = np.concatenate([g.from_ix(ix), p.ox])
    y = np.concatenate([g.from_iy(iy), p.oy])
    return x, y, np.concatenate([p.w, p.ow]), np.concatenate([p.h, p.oh])


def _pairs(p: Problem, ix: np.ndarray, iy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """overlap_pairs of the movable macros at grid positions (ix, iy) and the obstacles. The
    last few answers are kept: the same positions are often tested several times in a row."""
    key = (ix.dtype.str, ix.tobytes(), iy.tobytes())
    hit = p.seen.get(key)
    if hit is None:
        hit = overlap_pairs(*_all_rects(p, ix, iy))
        if len(p.seen) >= 4:
            del p.seen[next(iter(p.seen))]
        p.seen[key] = hit
    return hit


def _conflicts(p: Problem, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """Movable macros overlapping another macro or an obstacle."""
    i, j = _pairs(p, ix, iy)
    bad = np.zeros(p.m + len(p.ox), dtype=bool)
    keep = (i < p.m) | (j < p.m)
    bad[i[keep]] = True
    bad[j[keep]] = True
    return bad[: p.m]


Constraints = dict[tuple[int, int], int]
"""(i, j) -> option: 0 i left of j, 1 j left of i, 2 i below j, 3 j below i (j >= m: an obstacle,
and the option is the obstacle side macro i goes to)."""


def _solve_constraints(p: Problem, cons: Constraints):
    keys = np.array(list(cons), dtype=np.int64).reshape(-1, 2)
    opt = np.array(list(cons.values()), dtype=np.int64)
    i, j = keys[:, 0], keys[:, 1]
    mm = j < p.m
    a, b, o = i[mm], j[mm], opt[mm]
    swap = (o == 1) | (o == 3)
    first, second = np.where(swap, b, a), np.where(swap, a, b)
    return solve(p, first, second, o < 2, bounds_of(p, i[~mm], j[~mm] - p.m, opt[~mm]))


def _rounds_from(p: Problem, cons: Constraints, rounds: int = MAX_ROUNDS):
    """Solve, add geometry-chosen constraints for the overlaps of the solution, repeat.
    Returns (ix, iy, constraints, clean)."""
    cons = dict(cons)
    ix, iy = p.tx.copy(), p.ty.copy()
    if cons:
        sol = _solve_constraints(p, cons)
        if sol is None:
            return ix, iy, cons, False
        ix, iy = sol
    for _ in range(rounds):
        i, j = _pairs(p, ix, iy)
        sel = (i < p.m) & np.array([(a, b) not in cons for a, b in zip(i.tolist(), j.tolist(), strict=True)], bool)
        i, j = i[sel], j[sel]
        if len(i) == 0:
            return ix, iy, cons, not _conflicts(p, ix, iy).any()
        mm = j < p.m
        f, s, hz = pair_directions(p, ix, iy, i[mm], j[mm])
        opts = np.where(f == i[mm], 0, 1) + np.where(hz, 0, 2)
        cons.update(zip(zip(i[mm].tolist(), j[mm].tolist(), strict=True), opts.tolist(), strict=True))
        side = obstacle_sides(p, ix, iy, i[~mm], j[~mm] - p.m)
        cons.update(zip(zip(i[~mm].tolist(), j[~mm].tolist(), strict=True), side.tolist(), strict=True))
        sol = _solve_constraints(p, cons)
        if sol is None:
            return ix, iy, cons, False
        ix, iy = sol
    return ix, iy, cons, not _conflicts(p, ix, iy).any()


def _cost(p: Problem, ix: np.ndarray, iy: np.ndarray) -> float:
    return float((np.abs(ix - p.tx) * p.grid.sx + np.abs(iy - p.ty) * p.grid.sy).sum())


def _lp_rounds(p: Problem) -> tuple[np.ndarray, np.ndarray, int]:
    """Constraint-graph LP from the overlap geometry; on small sets, then a local search over the
    separation directions that keeps any improvement."""
    ix, iy, cons, clean = _rounds_from(p, {})
    if clean and p.m <= SMALL and len(cons) <= 3 * SMALL:
        ix, iy, cons = _local_search(p, ix, iy, cons)
    return ix, iy, len(cons)


def _local_search(p: Problem, ix: np.ndarray, iy: np.ndarray, cons: Constraints):
    """Try the other separation directions of each constraint of the clean solution (ix, iy),
    completing each trial with geometry-chosen constraints, and keep any improvement (at most
    3 passes and SEARCH_TRIALS trials). Returns (ix, iy, constraints)."""
    best = _cost(p, ix, iy)
    trials = SEARCH_TRIALS
    for _ in range(3):
        improved = False
        for key in list(cons):
            for alt in range(4):
                if alt == cons[key]:
                    continue
                if trials <= 0:
                    return ix, iy, cons
                trials -= 1
                trial = dict(cons)
                trial[key] = alt
                tx, ty, tcons, tclean = _rounds_from(p, trial, rounds=4)
                c = _cost(p, tx, ty) if tclean else np.inf
                if c < best - 1e-9:
                    ix, iy, cons, best, improved = tx, ty, tcons, c, True
                    break
        if not improved:
            break
    return ix, iy, cons


def _branch_and_bound(p: Problem, ix: np.ndarray, iy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth-first branch and bound from the legal incumbent (ix, iy) over the separation of the
    overlapping pairs: a node's LP (constraints for the pairs branched on so far) bounds every
    completion from below, and a node whose LP solution has no overlap is legal. Branches on the
    pair of largest overlap, its options cheapest first; at most BB_BUDGET LP solves."""
    best: list = [_cost(p, ix, iy), ix, iy]
    budget = [BB_BUDGET]

    def dfs(cons: Constraints, sx: np.ndarray, sy: np.ndarray) -> None:
        key = _largest_overlap(p, sx, sy)
        if key is None:
            c = _cost(p, sx, sy)
            if c < best[0] - 1e-9:
                best[:] = [c, sx, sy]
            return
        if key in cons:  # cannot happen: a constrained pair is separated in the LP solution
            return
        kids = []
        for opt in range(4):
            if budget[0] <= 0:
                return
            budget[0] -= 1
            trial = {**cons, key: opt}
            sol = _solve_constraints(p, trial)
            if sol is not None and (c := _cost(p, *sol)) < best[0] - 1e-9:
                kids.append((c, opt, trial, sol))
        for c, _, trial, sol in sorted(kids, key=lambda k: k[:2]):
            if c < best[0] - 1e-9:
                dfs(trial, *sol)

    dfs({}, p.tx, p.ty)
    return best[1], best[2]


def _largest_overlap(p: Problem, ix: np.ndarray, iy: np.ndarray) -> tuple[int, int] | None:
    """The overlapping pair (movable i, macro or obstacle j) of largest overlap area, or None."""
    x, y, w, h = _all_rects(p, ix, iy)
    i, j = _pairs(p, ix, iy)
    sel = i < p.m
    if not sel.any():
        return None
    i, j = i[sel], j[sel]
    ox = np.minimum(x[i] + w[i], x[j] + w[j]) - np.maximum(x[i], x[j])
    oy = np.minimum(y[i] + h[i], y[j] + h[j]) - np.maximum(y[i], y[j])
    k = int(np.argmax(ox * oy))
    return int(i[k]), int(j[k])


def _refine(p: Problem, rx: np.ndarray, ry: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """LP rounds whose separation directions are read off the legal solution (rx, ry), so the LP
    stays feasible (that solution satisfies it) and its optimum displaces no more than it does.
    Small, sparse sets: first with constraints only where overlaps appear; then (otherwise: only)
    with every neighbouring pair of the legal solution constrained from the start (fewer rounds,
    and no all-pairs constraint set when the targets are stacked on one spot)."""
    seeded = 0.5 * float(np.median(np.minimum(p.w, p.h)))
    dense = len(_pairs(p, p.tx, p.ty)[0]) > DENSE * p.m
    for grow in ((None, seeded) if p.m <= 200 and not dense else (seeded,)):
        sol = _refine_rounds(p, rx, ry, grow)
        if sol is not None:
            return sol
    return rx, ry


def _refine_rounds(p: Problem, rx: np.ndarray, ry: np.ndarray, grow: float | None):
    g = p.grid
    x, y = g.from_ix(rx), g.from_iy(ry)
    size = p.m + len(p.ox)  # a pair (i, j) is the code i * size + j: sorted codes = sorted pairs
    pairs = np.zeros(0, np.int64)
    ix, iy = p.tx.copy(), p.ty.copy()

    def codes(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        sel = i < p.m
        return i[sel].astype(np.int64) * size + j[sel]

    def solve_pairs():
        a, b = pairs // size, pairs % size
        mm = b < p.m
        first, second, horiz = _legal_directions(p, x, y, a[mm], b[mm])
        k, o = a[~mm], b[~mm] - p.m
        return solve(p, first, second, horiz, bounds_of(p, k, o, _legal_sides(p, x, y, k, o)))

    if grow is not None:  # seed with the neighbours in the legal solution
        ax, ay, aw, ah = _all_rects(p, rx, ry)
        pairs = np.unique(codes(*overlap_pairs(ax - grow, ay - grow, aw + 2 * grow, ah + 2 * grow)))
        sol = solve_pairs()
        if sol is None:  # cannot happen with consistent constraints
            return None
        ix, iy = sol
    for _ in range(MAX_ROUNDS):
        new = np.setdiff1d(codes(*_pairs(p, ix, iy)), pairs)
        if len(new) == 0:
            return None if _conflicts(p, ix, iy).any() else (ix, iy)
        pairs = np.union1d(pairs, new)
        sol = solve_pairs()
        if sol is None:
            return None
        ix, iy = sol
    return None if _conflicts(p, ix, iy).any() else (ix, iy)


def _search_from_legal(p: Problem, rx: np.ndarray, ry: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Small sets after the greedy fallback: constraints read off the legal (rx, ry) for every pair
    that overlaps at the targets or in the LP's solution (feasible: (rx, ry) satisfies them), then
    the local search over their directions. Never worse than (rx, ry)."""
    x, y = p.grid.from_ix(rx), p.grid.from_iy(ry)
    cons: Constraints = {}
    ix, iy = p.tx.copy(), p.ty.copy()
    for _ in range(MAX_ROUNDS):
        i, j = _pairs(p, ix, iy)
        sel = i < p.m
        new = {(a, b) for a, b in zip(i[sel].tolist(), j[sel].tolist(), strict=True)} - cons.keys()
        if not new:
            break
        cons.update(_legal_constraints(p, x, y, np.array(sorted(new), dtype=np.int64)))
        sol = _solve_constraints(p, cons)
        if sol is None:  # cannot happen: (rx, ry) satisfies every constraint
            return rx, ry
        ix, iy = sol
    if _conflicts(p, ix, iy).any() or _cost(p, ix, iy) > _cost(p, rx, ry):
        return rx, ry
    return _local_search(p, ix, iy, cons)[:2]


def _legal_constraints(p: Problem, x: np.ndarray, y: np.ndarray, pairs: np.ndarray) -> Constraints:
    """The option (as in Constraints) that holds in the legal (x, y) for each pair (i < j)."""
    i, j = pairs[:, 0], pairs[:, 1]
    mm = j < p.m
    first, _, horiz = _legal_directions(p, x, y, i[mm], j[mm])
    opts = np.where(first == i[mm], 0, 1) + np.where(horiz, 0, 2)
    sides = _legal_sides(p, x, y, i[~mm], j[~mm] - p.m)
    keys = [*zip(i[mm].tolist(), j[mm].tolist(), strict=True), *zip(i[~mm].tolist(), j[~mm].tolist(), strict=True)]
    return dict(zip(keys, [*opts.tolist(), *sides.tolist()], strict=True))


def _legal_directions(p: Problem, x: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Separation of each pair as it holds in the legal (x, y); where both axes hold, the one the
    targets need less movement for."""
    g = p.grid
    sep = np.stack(
        [
            x[a] + p.w[a] <= x[b] + EPS,
            x[b] + p.w[b] <= x[a] + EPS,
            y[a] + p.h[a] <= y[b] + EPS,
            y[b] + p.h[b] <= y[a] + EPS,
        ],
        axis=1,
    )
    tx, ty = g.from_ix(p.tx), g.from_iy(p.ty)
    need = np.stack(
        [
            np.clip(tx[a] + p.w[a] - tx[b], 0, None),
            np.clip(tx[b] + p.w[b] - tx[a], 0, None),
            np.clip(ty[a] + p.h[a] - ty[b], 0, None),
            np.clip(ty[b] + p.h[b] - ty[a], 0, None),
        ],
        axis=1,
    )
    need[~sep] = np.inf
    c = np.argmin(need, axis=1)
    first = np.where((c == 0) | (c == 2), a, b)
    second = np.where((c == 0) | (c == 2), b, a)
    return first, second, c < 2


def _legal_sides(p: Problem, x: np.ndarray, y: np.ndarray, k: np.ndarray, o: np.ndarray) -> np.ndarray:
    """Side of each obstacle that macro k lies on in the legal (x, y) (the cheapest if several)."""
    g = p.grid
    sep = np.stack(
        [
            x[k] + p.w[k] <= p.ox[o] + EPS,
            p.ox[o] + p.ow[o] <= x[k] + EPS,
            y[k] + p.h[k] <= p.oy[o] + EPS,
            p.oy[o] + p.oh[o] <= y[k] + EPS,
        ],
        axis=1,
    )
    tx, ty = g.from_ix(p.tx[k]), g.from_iy(p.ty[k])
    need = np.stack(
        [
            np.clip(tx + p.w[k] - p.ox[o], 0, None),
            np.clip(p.ox[o] + p.ow[o] - tx, 0, None),
            np.clip(ty + p.h[k] - p.oy[o], 0, None),
            np.clip(p.oy[o] + p.oh[o] - ty, 0, None),
        ],
        axis=1,
    )
    need[~sep] = np.inf
    return np.argmin(need, axis=1)


def _greedy_repair(d: Design, idx: np.ndarray, p: Problem, ix, iy, bad: np.ndarray):
    """Greedy repair, trying strategies in turn until one packs every macro:
    re-place only a conflicting subset (largest first, then left to right), then every macro
    (largest first, then bottom-left first)."""
    area = p.w * p.h
    dropped = _drop_set(p, ix, iy)
    every = np.ones(p.m, bool)
    corner = (np.zeros(p.m), np.zeros(p.m))  # bottom-left packing, targets ignored (LP refinement follows)
    tries = [
        ("conflicting, largest first", dropped, np.argsort(-area, kind="stable"), None),
        ("conflicting, left to right", dropped, np.lexsort((p.ty, p.tx)), None),
        ("all, largest first", every, np.argsort(-area, kind="stable"), None),
        ("all, bottom-left first", every, np.lexsort((p.tx, p.ty)), None),
        ("bottom-left packing, largest first", every, np.argsort(-area, kind="stable"), corner),
        ("bottom-left packing, tallest first", every, np.lexsort((-p.w, -p.h)), corner),
        ("bottom-left packing, widest first", every, np.lexsort((-p.h, -p.w)), corner),
    ]
    for label, drop, order, targets in tries:
        sol = _replace(p, ix, iy, drop, order, targets)
        if sol is not None:
            log.info("macro legalizer: greedy repair (%s) re-placed %d macros", label, int(drop.sum()))
            return sol
    raise PlacementError(
        f"{d.name}: the greedy fallback found no free legal spot for some of the {p.m} macros "
        f"(macro area {float(area.sum()):.6g} in a core of {(p.grid.xh - p.grid.x0) * (p.grid.yh - p.grid.y0):.6g}); "
        "the macros do not pack into the core around the obstacles"
    )


def _drop_set(p: Problem, ix, iy) -> np.ndarray:
    """A set of movable macros whose removal leaves no overlap: for every conflicting pair, the
    movable one, or the smaller of two movable ones."""
    i, j = _pairs(p, ix, iy)
    area = p.w * p.h
    dropped = np.zeros(p.m, dtype=bool)
    for a, b in zip(i.tolist(), j.tolist(), strict=True):
        if a >= p.m and b >= p.m:
            continue
        if (a < p.m and dropped[a]) or (b < p.m and dropped[b]):
            continue
        if b >= p.m:
            dropped[a] = True
        else:
            dropped[a if area[a] < area[b] else b] = True
    return dropped


def _replace(p: Problem, ix, iy, drop: np.ndarray, order: np.ndarray, targets=None):
    """Place the dropped macros, in `order`, on a free spot near their targets (grid indices; the
    problem's own by default): the coarse raster first, the exact candidate search where the
    raster finds nothing."""
    g = p.grid
    gx, gy = (p.tx, p.ty) if targets is None else targets
    ix, iy = ix.copy(), iy.copy()
    keep = ~drop
    rx = [np.concatenate([g.from_ix(ix[keep]), p.ox])]
    ry = [np.concatenate([g.from_iy(iy[keep]), p.oy])]
    rw = [np.concatenate([p.w[keep], p.ow])]
    rh = [np.concatenate([p.h[keep], p.oh])]
    raster = Raster(g)
    raster.mark(rx[0], ry[0], rw[0], rh[0])
    tx, ty = g.from_ix(gx), g.from_iy(gy)
    for k in order[drop[order]].tolist():
        spot = raster.find(p.w[k], p.h[k], tx[k], ty[k])
        if spot is not None:
            sx, sy = float(np.round(g.to_ix(spot[0]))), float(np.round(g.to_iy(spot[1])))
        else:
            ax, ay, aw, ah = (np.concatenate(v) for v in (rx, ry, rw, rh))
            found = nearest_free(g, p.w[k], p.h[k], gx[k], gy[k], ax, ay, aw, ah)
            if found is None:
                return None
            sx, sy = found
        ix[k], iy[k] = sx, sy
        x, y = g.from_ix(sx), g.from_iy(sy)
        raster.mark(np.array([x]), np.array([y]), np.array([p.w[k]]), np.array([p.h[k]]))
        rx.append(np.array([x]))
        ry.append(np.array([y]))
        rw.append(np.array([p.w[k]]))
        rh.append(np.array([p.h[k]]))
    return ix, iy


def _verify(d: Design, idx: np.ndarray, p: Problem, x: np.ndarray, y: np.ndarray) -> None:
    g = p.grid
    names = d.node_names
    out = (x < g.x0 - EPS) | (y < g.y0 - EPS) | (x + p.w > g.xh + EPS) | (y + p.h > g.yh + EPS)
    if out.any():
        raise PlacementError(f"internal: macro {names[idx[out][0]]!r} left the core after legalization")
    off = ~g.on_grid(x, y)
    if off.any():
        raise PlacementError(f"internal: macro {names[idx[off][0]]!r} is off the site/row grid after legalization")
    gi, gj = g.to_ix(x), g.to_iy(y)
    bad = _conflicts(p, gi, gj)
    if bad.any():
        raise PlacementError(f"internal: macro {names[idx[bad][0]]!r} still overlaps after legalization")
