"""The macro legalizer against an exact optimum: a big-M MILP (scipy's HiGHS) of the least total L1
displacement that leaves no two macros overlapping, on small random macro-only designs.

The designs use a unit grid (site width 1, row height 1), integer sizes and integer positions inside
the core, so the legalizer's snapped targets are the input positions themselves and the reference
optimises over the very lattice the legalizer may use. Grid snapping therefore costs nothing and
the bound has no absolute slack: displacement <= 1.05 * exact.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, milp

from flow.macrolegal import legalize_macros
from flow.macrolegal.geometry import overlap_pairs
from flow.macrolegal.synth import macro_design
from tests.legalizer.test_macro_legalizer import assert_legal, brute_overlaps

CORE = 100.0
TIME_LIMIT = 10.0  # seconds of HiGHS per case (the slowest case takes ~4 s); unproven cases are skipped


def exact_displacement(design, time_limit: float = TIME_LIMIT) -> tuple[float, bool]:
    """(least total L1 displacement of the design's nodes, proven optimal): see exact_solution."""
    fun, proven, _, _ = exact_solution(design, time_limit)
    return fun, proven


def exact_solution(design, time_limit: float = TIME_LIMIT):
    """(least total L1 displacement, proven optimal, x, y) over integer positions inside the core
    with no two nodes overlapping; (nan, False, None, None) if HiGHS finds no solution in time.

    A pair gets a binary per way to separate it (i left of j, j left of i, i below j, j below i),
    at least one of which holds, by big-M rows (M = the core side). Pairs enter lazily: first those
    that overlap at the start, then any that overlap in the MILP's solution, until none does. That
    solution is legal and optimal for a relaxation of the full model, hence optimal for it.
    """
    w, h = design.width, design.height
    active = set(zip(*(a.tolist() for a in overlap_pairs(design.placement.x, design.placement.y, w, h)), strict=True))
    deadline = time.perf_counter() + time_limit
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            return float("nan"), False, None, None
        fun, proven, x, y = _milp(design, active, left)
        if x is None:
            return fun, False, None, None
        new = set(zip(*(a.tolist() for a in overlap_pairs(x, y, w, h)), strict=True)) - active
        if not new:
            return fun, proven, x, y
        active |= new


def _milp(design, pairs: set[tuple[int, int]], time_limit: float):
    """The model with disjunctions for `pairs` only."""
    n = design.num_nodes
    w, h = design.width, design.height
    x0, y0 = design.placement.x, design.placement.y
    xl, yl, xh, yh = design.core
    X, Y, U, V = (np.arange(n) + k * n for k in range(4))  # x, y, |dx|, |dy|; then the binaries
    rows: list[dict[int, float]] = []
    lo: list[float] = []
    hi: list[float] = []

    def row(coef: dict[int, float], lower: float, upper: float) -> None:
        rows.append(coef)
        lo.append(lower)
        hi.append(upper)

    for k in range(n):  # U >= |X - x0|, V >= |Y - y0|
        row({X[k]: 1, U[k]: -1}, -np.inf, x0[k])
        row({X[k]: -1, U[k]: -1}, -np.inf, -x0[k])
        row({Y[k]: 1, V[k]: -1}, -np.inf, y0[k])
        row({Y[k]: -1, V[k]: -1}, -np.inf, -y0[k])
    nb = 0
    for i, j in sorted(pairs):
        cover = {}
        for a, c, size, M in (
            (X[i], X[j], w[i], xh - xl),
            (X[j], X[i], w[j], xh - xl),
            (Y[i], Y[j], h[i], yh - yl),
            (Y[j], Y[i], h[j], yh - yl),
        ):
            b = 4 * n + nb
            nb += 1
            row({int(a): 1, int(c): -1, b: M}, -np.inf, M - size)  # b = 1: first + size <= second
            cover[b] = 1.0
        row(cover, 1, np.inf)
    A = sparse.lil_matrix((len(rows), 4 * n + nb))
    for r, coef in enumerate(rows):
        for col, val in coef.items():
            A[r, col] = val
    lb = np.concatenate([np.full(n, xl), np.full(n, yl), np.zeros(2 * n + nb)])
    ub = np.concatenate([xh - w, yh - h, np.full(2 * n, np.inf), np.ones(nb)])
    cost = np.concatenate([np.zeros(2 * n), np.ones(2 * n), np.zeros(nb)])
    # unit grid: positions are integers (with the binaries fixed the LP is integral anyway)
    integrality = np.concatenate([np.ones(2 * n), np.zeros(2 * n), np.ones(nb)])
    res = milp(
        cost,
        constraints=LinearConstraint(A.tocsr(), lo, hi),
        bounds=Bounds(lb, ub),
        integrality=integrality,
        options={"time_limit": time_limit, "mip_rel_gap": 1e-9},
    )
    if res.x is None:
        return float("nan"), False, None, None
    z = np.round(res.x)
    return float(res.fun), res.status == 0, z[X], z[Y]


def _sizes(rng, n: int, util: float):
    side = np.sqrt(util * CORE * CORE / n)
    w, h = rng.uniform(0.6, 1.4, n) * side, rng.uniform(0.6, 1.4, n) * side
    s = np.sqrt(util * CORE * CORE / (w * h).sum())
    return np.maximum(2, np.round(w * s)), np.maximum(2, np.round(h * s))


def scattered_case(seed: int):
    """n = 5 + seed integer-sized macros at uniformly random integer spots on a 100 x 100 unit-grid
    core, utilisation 0.3-0.6, redrawn until at least 3 pairs overlap (4..10 in practice)."""
    rng = np.random.default_rng(1000 + seed)
    n, util = 5 + seed, 0.3 + 0.1 * (seed % 4)
    while True:
        w, h = _sizes(rng, n, util)
        x, y = np.floor(rng.uniform(0, CORE - w + 1)), np.floor(rng.uniform(0, CORE - h + 1))
        if brute_overlaps(x, y, w, h) >= 3:
            return macro_design(w, h, x, y, core=(CORE, CORE), row_h=1.0, site=1.0)


def perturbed_case(seed: int):
    """A placer's nearly legal result: a legal placement (one macro per cell of a grid) of
    n = 5 + seed % 16 integer-sized macros on a 100 x 100 unit-grid core, utilisation 0.3-0.6,
    then 3..6 macros shifted by up to 0.6 cell, redrawn until 4..10 pairs overlap."""
    rng = np.random.default_rng(2000 + seed)
    n = 5 + seed % 16
    util = 0.3 + 0.1 * (seed % 4)
    kx = int(np.ceil(np.sqrt(n)))
    ky = int(np.ceil(n / kx))
    cx, cy = np.floor(CORE / kx), np.floor(CORE / ky)
    f = np.sqrt(util * kx * ky / n)  # mean macro side / cell side
    while True:
        cell = rng.permutation(kx * ky)[:n]
        a = rng.uniform(0.8, 1.25, n)
        w = np.clip(np.round(cx * f * a * rng.uniform(0.85, 1.15, n)), 2, cx)
        h = np.clip(np.round(cy * f / a * rng.uniform(0.85, 1.15, n)), 2, cy)
        x = (cell % kx) * cx + np.floor(rng.uniform(0, cx - w + 1))
        y = (cell // kx) * cy + np.floor(rng.uniform(0, cy - h + 1))
        moved = rng.permutation(n)[: rng.integers(3, 7)]
        x[moved] = np.clip(x[moved] + np.round(rng.uniform(-0.6, 0.6, len(moved)) * cx), 0, CORE - w[moved])
        y[moved] = np.clip(y[moved] + np.round(rng.uniform(-0.6, 0.6, len(moved)) * cy), 0, CORE - h[moved])
        if 4 <= brute_overlaps(x, y, w, h) <= 10:
            return macro_design(w, h, x, y, core=(CORE, CORE), row_h=1.0, site=1.0)


def check_near_exact(d):
    res = legalize_macros(d, d.placement)
    assert_legal(d, res.placement)
    exact, proven, ex, ey = exact_solution(d)
    if not proven:
        pytest.skip(f"HiGHS did not prove optimality in {TIME_LIMIT} s (best {exact})")
    assert brute_overlaps(ex, ey, d.width, d.height) == 0  # the reference is itself legal ...
    assert exact == pytest.approx(np.abs(ex - d.placement.x).sum() + np.abs(ey - d.placement.y).sum())
    assert exact <= res.displacement_total + 1e-6  # ... and no worse than any legal placement
    assert res.displacement_total <= 1.05 * exact, (res.displacement_total, exact)


# Measured (legalizer vs exact): every case below is at the exact optimum (ratio 1.000; perturbed 8,
# 11, 12, 14, 15 and scattered 2, 3 were 1.25, 1.29, 1.08, 1.65, 1.24, 2.75, 1.69 while the search
# over separation directions stopped at 12 macros and skipped the greedy fallback's result). Up to
# legalize.SMALL (20) macros the legalizer searches the directions from its legal solution (local
# search, then branch and bound over the overlapping pairs, both bounded by LP solves).
PERTURBED = list(range(16))
SCATTERED = list(range(6))


@pytest.mark.parametrize("seed", PERTURBED)
def test_nearly_legal_sets_near_exact_optimum(seed):
    check_near_exact(perturbed_case(seed))


@pytest.mark.parametrize("seed", SCATTERED)
def test_scattered_sets_near_exact_optimum(seed):
    check_near_exact(scattered_case(seed))
