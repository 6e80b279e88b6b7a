"""The macro legalizer: exact legality on random sets, near-LP-optimal displacement on small cases,
clear errors when impossible, and DREAMPlace's illegal ibm06 result made legal."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import linprog

from flow.errors import PlacementError
from flow.macrolegal import legalize_macros
from flow.macrolegal.synth import macro_design, random_macros
from tests.conftest import REFERENCE, bench_aux


def brute_overlaps(x, y, w, h) -> int:
    """Number of overlapping pairs, by the all-pairs definition (independent of the module)."""
    ox = np.minimum(x[:, None] + w[:, None], (x + w)[None, :]) - np.maximum(x[:, None], x[None, :])
    oy = np.minimum(y[:, None] + h[:, None], (y + h)[None, :]) - np.maximum(y[:, None], y[None, :])
    hit = (ox > 1e-9) & (oy > 1e-9)
    return int(np.triu(hit, 1).sum())


def assert_legal(d, p, idx=None):
    idx = np.arange(d.num_nodes) if idx is None else idx
    x, y, w, h = p.x[idx], p.y[idx], d.width[idx], d.height[idx]
    xl, yl, xh, yh = d.core
    assert brute_overlaps(x, y, w, h) == 0
    assert (x >= xl - 1e-9).all() and (y >= yl - 1e-9).all()
    assert (x + w <= xh + 1e-9).all() and (y + h <= yh + 1e-9).all()
    sx, sy = d.rows.site_spacing[0], d.rows.row_height
    assert np.allclose((x - xl) / sx, np.round((x - xl) / sx))
    assert np.allclose((y - yl) / sy, np.round((y - yl) / sy))


@pytest.mark.parametrize(
    ("n", "util", "seed"), [(10, 0.3, 0), (10, 0.6, 1), (100, 0.3, 2), (100, 0.6, 3), (1000, 0.3, 4), (1000, 0.55, 5)]
)
def test_random_sets_become_legal(n, util, seed):
    d = random_macros(n, seed, util)
    p = d.placement
    assert brute_overlaps(p.x, p.y, d.width, d.height) > 0
    res = legalize_macros(d, p)
    assert_legal(d, res.placement)
    disp = np.abs(res.placement.x - p.x) + np.abs(res.placement.y - p.y)
    assert res.displacement_total == pytest.approx(disp.sum())
    assert res.displacement_max == pytest.approx(disp.max())
    assert res.seconds < 20


@pytest.mark.parametrize("n", [60, 500])
def test_stacked_at_one_spot(n):
    """Everything thrown to the core centre (a placer's start, a generated design's .pl) still packs,
    fast: no all-pairs LP."""
    rng = np.random.default_rng(n)
    w, h = rng.uniform(15, 40, n).round(), rng.uniform(15, 40, n).round()
    d = macro_design(w, h, np.full(n, 475.0), np.full(n, 480.0))
    res = legalize_macros(d, d.placement)
    assert_legal(d, res.placement)
    assert res.seconds < 20


def test_legal_input_unchanged():
    d = macro_design(np.array([100.0, 100.0]), np.array([50.0, 50.0]), np.array([0.0, 100.0]), np.array([0.0, 0.0]))
    res = legalize_macros(d, d.placement)
    assert res.moved == 0 and res.displacement_total == 0
    np.testing.assert_array_equal(res.placement.x, d.placement.x)


def test_fixed_macros_are_obstacles():
    rng = np.random.default_rng(7)
    n = 40
    w, h = rng.uniform(40, 120, n).round(), rng.uniform(40, 120, n).round()
    x, y = rng.uniform(0, 1000 - w).round(), (rng.uniform(0, 1000 - h) // 10 * 10)
    fixed = np.zeros(n, bool)
    fixed[:3] = True
    x[:3], y[:3] = [100, 400, 700], [100, 400, 700]
    d = macro_design(w, h, x, y, fixed=fixed)
    res = legalize_macros(d, d.placement)
    assert_legal(d, res.placement)
    np.testing.assert_array_equal(res.placement.x[:3], x[:3])
    np.testing.assert_array_equal(res.placement.y[:3], y[:3])


def test_movable_mask_limits_what_moves():
    d = random_macros(30, 11, 0.3)
    movable = np.zeros(30, bool)
    movable[::2] = True
    # make the kept macros non-overlapping among themselves by spreading them on a diagonal
    p = d.placement.copy()
    keep = np.flatnonzero(~movable)
    p.x[keep] = np.arange(len(keep)) * 60.0
    p.y[keep] = np.arange(len(keep)) * 60.0
    d.width[keep] = d.height[keep] = 50.0
    res = legalize_macros(d, p, movable=movable)
    np.testing.assert_array_equal(res.placement.x[keep], p.x[keep])
    assert_legal(d, res.placement)


def lp_lower_bound(d, pairs) -> float:
    """min over every choice of separation direction for the overlapping `pairs` of the L1 LP:
    a lower bound on the optimal legal displacement (other pairs left unconstrained)."""
    n = d.num_nodes
    w, h, x0, y0 = d.width, d.height, d.placement.x, d.placement.y
    xl, yl, xh, yh = d.core
    c = np.concatenate([np.zeros(2 * n), np.ones(2 * n)])
    best = np.inf
    for choice in itertools.product(range(4), repeat=len(pairs)):
        A, b = [], []
        for k in range(n):  # |X - x0| <= U, |Y - y0| <= V
            for s, var, t in ((1, k, x0[k]), (-1, k, -x0[k]), (1, n + k, y0[k]), (-1, n + k, -y0[k])):
                row = np.zeros(4 * n)
                row[var] = s
                row[var + 2 * n] = -1
                A.append(row)
                b.append(t)
        for (i, j), ch in zip(pairs, choice, strict=True):
            row = np.zeros(4 * n)
            a, bb, size, off = [(i, j, w[i], 0), (j, i, w[j], 0), (i, j, h[i], n), (j, i, h[j], n)][ch]
            row[off + a], row[off + bb] = 1, -1
            A.append(row)
            b.append(-size)
        bounds = [(xl, xh - w[k]) for k in range(n)] + [(yl, yh - h[k]) for k in range(n)] + [(0, None)] * (2 * n)
        res = linprog(c, A_ub=np.array(A), b_ub=np.array(b), bounds=bounds, method="highs")
        if res.status == 0:
            best = min(best, res.fun)
    return best


@pytest.mark.parametrize("seed", range(8))
def test_small_cases_near_lp_optimum(seed):
    rng = np.random.default_rng(100 + seed)
    for _ in range(200):  # draw a case with 1..4 overlapping pairs
        n = int(rng.integers(3, 7))
        w, h = rng.integers(10, 40, n).astype(float), rng.integers(10, 40, n).astype(float)
        x, y = rng.integers(0, 70, n).astype(float), rng.integers(0, 70, n).astype(float)
        d = macro_design(w, h, x, y, core=(100.0, 100.0), row_h=1.0)
        ox = np.minimum(x[:, None] + w[:, None], x + w) - np.maximum(x[:, None], x)
        oy = np.minimum(y[:, None] + h[:, None], y + h) - np.maximum(y[:, None], y)
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n) if ox[i, j] > 0 and oy[i, j] > 0]
        if 1 <= len(pairs) <= 4:
            break
    res = legalize_macros(d, d.placement)
    assert_legal(d, res.placement)
    lb = lp_lower_bound(d, pairs)
    assert res.displacement_total <= 1.2 * lb + 2.0, (res.displacement_total, lb)


def test_impossible_cases_raise():
    # total macro area above the core area
    d = macro_design(np.full(5, 300.0), np.full(5, 300.0), np.zeros(5), np.zeros(5), core=(500.0, 500.0))
    with pytest.raises(PlacementError, match="exceeds the core area"):
        legalize_macros(d, d.placement)
    # a macro wider than the core
    d = macro_design(np.array([600.0]), np.array([50.0]), np.zeros(1), np.zeros(1), core=(500.0, 500.0))
    with pytest.raises(PlacementError, match="does not fit in the core"):
        legalize_macros(d, d.placement)
    # fits by area but not by shape: two 60x60 in a 100x100 core
    d = macro_design(np.full(2, 60.0), np.full(2, 60.0), np.zeros(2), np.zeros(2), core=(100.0, 100.0))
    with pytest.raises(PlacementError, match="do not pack"):
        legalize_macros(d, d.placement)


def test_nan_position_raises():
    d = random_macros(5, 0)
    p = d.placement.copy()
    p.x[2] = np.nan
    with pytest.raises(PlacementError, match="'m2'.*NaN"):
        legalize_macros(d, p)


def test_dreamplace_ibm06_made_legal():
    from flow.bookshelf import read_design, read_placement

    d = read_design(bench_aux("iccad04/ibm06/ibm06.aux"))
    pl = REFERENCE / "dreamplace-iccad04" / "ibm06.final.pl"
    if not pl.exists():
        pytest.skip(f"{pl} not available")
    p = read_placement(pl, d)
    dm = d.with_placement(p)
    idx = np.flatnonzero(dm.macro_mask)
    w, h = dm.oriented_size()
    assert brute_overlaps(p.x[idx], p.y[idx], w[idx], h[idx]) == 2
    res = legalize_macros(d, p)
    q = res.placement
    assert brute_overlaps(q.x[idx], q.y[idx], w[idx], h[idx]) == 0
    assert res.moved <= 4
    assert res.displacement_max <= 32  # the hand fix moved 21 and 9 sites
    assert res.seconds < 5


def test_cli_legalize_macros(tmp_path):
    aux = bench_aux("iccad04/ibm06/ibm06.aux")
    pl = REFERENCE / "dreamplace-iccad04" / "ibm06.final.pl"
    if not pl.exists():
        pytest.skip(f"{pl} not available")
    out = tmp_path / "ibm06.legal.pl"
    cmd = [sys.executable, "-m", "flow.cli", "legalize-macros", str(aux), str(pl), "--out", str(out), "--json"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert '"moved": 2' in r.stdout
    from flow.bookshelf import read_design, read_placement

    d = read_design(aux)
    q = read_placement(out, d)
    idx = np.flatnonzero(d.with_placement(q).macro_mask)
    assert brute_overlaps(q.x[idx], q.y[idx], d.width[idx], d.height[idx]) == 0


def test_fuzz_with_obstacles():
    """Random sets at 20-70% utilization with a few fixed macros: always legal, obstacles untouched."""
    rng = np.random.default_rng(42)
    for _ in range(20):
        n, util = int(rng.integers(5, 80)), rng.uniform(0.2, 0.7)
        side = np.sqrt(util * 1e6 / n)
        w = np.maximum(15, rng.uniform(0.3, 1.7, n) * side)
        h = np.maximum(12, rng.uniform(0.3, 1.7, n) * side)
        s = np.sqrt(util * 1e6 / (w * h).sum())
        w, h = np.minimum(999, (w * s).round(1)), np.minimum(999, np.maximum(12, (h * s).round(1)))
        x, y = rng.uniform(0, 1000 - w), rng.uniform(0, 1000 - h)
        fixed = np.zeros(n, bool)
        for k in np.flatnonzero(rng.random(n) < 0.1):  # fixed macros that do not overlap each other
            f = np.flatnonzero(fixed)
            if brute_overlaps(x[[*f, k]], y[[*f, k]], w[[*f, k]], h[[*f, k]]) == 0:
                fixed[k] = True
        d = macro_design(w, h, x, y, fixed=fixed)
        res = legalize_macros(d, d.placement)
        assert_legal(d, res.placement, np.flatnonzero(~fixed))
        q = res.placement
        assert brute_overlaps(q.x, q.y, w, h) == 0
        np.testing.assert_array_equal(q.x[fixed], x[fixed])


@pytest.mark.parametrize("seed", [0, 1])
def test_split_shift_lp_is_the_same_lp(monkeypatch, seed):
    """The split-shift formulation (used from SPLIT_LP_MACROS macros) solves the same LP: on every set of
    constraints the legalizer builds its optimum equals the deviation formulation's; its result is legal."""
    from flow.macrolegal import lp

    pairs = []
    original = lp._solve_split

    def both(p, first, second, horiz, bounds):
        a, b = original(p, first, second, horiz, bounds), lp._solve_deviation(p, first, second, horiz, bounds)
        assert (a is None) == (b is None)
        if a is not None:
            cost = [float((np.abs(x - p.tx) * p.grid.sx + np.abs(y - p.ty) * p.grid.sy).sum()) for x, y in (a, b)]
            pairs.append(cost)
        return a

    monkeypatch.setattr(lp, "SPLIT_LP_MACROS", 1)
    monkeypatch.setattr(lp, "_solve_split", both)
    d = random_macros(300, seed, 0.4)
    res = legalize_macros(d, d.placement)
    assert_legal(d, res.placement)
    assert pairs and all(a == pytest.approx(b, rel=1e-9, abs=1e-6) for a, b in pairs)
