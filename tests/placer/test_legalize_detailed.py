"""Cell legalizer (always legal or raises) and detailed placement (never worse, stays legal)."""

from __future__ import annotations

import numpy as np
import pytest

from flow.errors import FlowError, PlacementError
from flow.metrics import hpwl
from flow.metrics.legality import check_legality
from flow.placer.detailed import DetailedPlacer, detailed_place
from flow.placer.legalize import legalize_cells
from flow.placer.params import PlacerParams
from tests.placer.tiny import random_legal, tiny_design


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("cost,order", [("quadratic", "center"), ("quadratic", "left"), ("displacement", "center")])
def test_legalizer_always_legal(seed, cost, order):
    util = [0.3, 0.6, 0.85, 0.95, 0.7, 0.5][seed]
    d = tiny_design(cells=250, macros=seed % 3, pads=10, util=util, seed=seed)
    p = d.placement.copy()
    rng = np.random.default_rng(seed)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    if seed % 2:  # everything piled at one spot, some outside the core
        p.x[cells] = rng.normal(20, 5, len(cells))
        p.y[cells] = rng.normal(-5, 3, len(cells))
    res = legalize_cells(d, p, cells, cost=cost, order=order)
    p.x[cells], p.y[cells] = res.x, res.y
    rep = check_legality(d, p)
    assert rep.legal, rep.to_dict()["violations"]
    assert res.displacement_max >= 0


def _squared_displacement(d, p, cells, res):
    w = d.width[cells]  # the quadratic cost's weight: the width in sites (sites are 1 wide here)
    return float((w * ((res.x - p.x[cells]) ** 2 + (res.y - p.y[cells]) ** 2)).sum())


@pytest.mark.parametrize("seed", range(3))
def test_quadratic_cost_counts_the_cells_it_pushes(seed):
    """Cells piled on one spot of a half-empty core: pricing a row by the squared moves of every cell
    its cluster pushes ends with less total squared displacement than pricing it by the appended
    cell's own move."""
    d = tiny_design(cells=120, macros=0, pads=4, util=0.4, seed=seed)
    cells = np.flatnonzero(d.cell_mask)
    p = d.placement.copy()
    rng = np.random.default_rng(seed)
    p.x[cells] = 60 + rng.normal(0, 2, len(cells))
    p.y[cells] = 80 + rng.normal(0, 2, len(cells))
    quad = legalize_cells(d, p, cells, cost="quadratic")
    own = legalize_cells(d, p, cells, cost="displacement")
    assert _squared_displacement(d, p, cells, quad) < 0.97 * _squared_displacement(d, p, cells, own)


def test_legalizer_rejects_unknown_cost():
    d = tiny_design(cells=20, macros=0, seed=3)
    with pytest.raises(FlowError, match="lg_cost 'cheap'"):
        legalize_cells(d, d.placement, np.flatnonzero(d.cell_mask), cost="cheap")


@pytest.mark.parametrize("seed", range(4))
def test_compiled_legalizer_gives_the_python_loops_positions(seed):
    """flow.placer.ops.abacus's two backends, numba and the Python loop (kernels "torch" picks it): the same
    positions, every cost and order."""
    d = tiny_design(cells=300, macros=seed % 3, pads=10, util=[0.5, 0.8, 0.95, 0.7][seed], seed=40 + seed)
    p = d.placement.copy()
    cells = np.flatnonzero(d.cell_mask & d.movable)
    if seed % 2:
        p.x[cells] = np.random.default_rng(seed).normal(40, 8, len(cells))
    for cost in ("quadratic", "displacement"):
        for order in ("center", "left"):
            a = legalize_cells(d, p, cells, cost=cost, order=order, kernels="torch")
            b = legalize_cells(d, p, cells, cost=cost, order=order, kernels="numba")
            assert np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y), (cost, order)


@pytest.mark.parametrize("kernels", ["torch", "numba"])
def test_legalizer_raises_when_full(kernels):
    d = tiny_design(cells=200, macros=2, util=0.6, seed=1)
    d.width[: 200] *= 3  # more cell width than row length
    cells = np.flatnonzero(d.cell_mask)
    with pytest.raises(PlacementError, match="exceeds the free row length|fits in no row"):
        legalize_cells(d, d.placement, cells, kernels=kernels)


def test_compiled_legalizer_names_the_cell_that_fits_nowhere():
    """Total width fits, one cell is wider than every segment: both paths name it."""
    d = tiny_design(cells=50, macros=0, pads=4, util=0.3, seed=5)
    d.width[7] = 130.0  # the rows are 120 sites long
    cells = np.flatnonzero(d.cell_mask)
    for kernels in ("torch", "numba"):
        with pytest.raises(PlacementError, match="cell 'o7' .*fits in no row segment"):
            legalize_cells(d, d.placement, cells, kernels=kernels)


def test_legalizer_rejects_nan():
    d = tiny_design(cells=50, macros=0, seed=2)
    p = d.placement.copy()
    p.x[3] = np.nan
    with pytest.raises(PlacementError, match="NaN"):
        legalize_cells(d, p, np.flatnonzero(d.cell_mask))


@pytest.mark.parametrize("seed", range(3))
def test_detailed_never_worse_and_legal(seed):
    d = tiny_design(cells=400, macros=2, pads=12, util=0.7, seed=10 + seed)
    p = random_legal(d, seed)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    h0 = hpwl(d, p)
    dp = DetailedPlacer(d, p, cells, seed)
    last = dp.hpwl()
    for move in (dp.global_move, dp.global_swap, dp.ism, dp.reorder, dp.shift, dp.global_move, dp.reorder, dp.shift):
        move()
        cur = dp.hpwl()
        assert cur <= last + 1e-6, move.__name__
        q = dp.placement()
        assert check_legality(d, q).legal, move.__name__
        last = cur
    q, st = detailed_place(d, p, cells, rounds=2, seed=seed)
    assert hpwl(d, q) < h0
    assert check_legality(d, q).legal
    assert st.hpwl_after <= st.hpwl_before


def test_detailed_rounds_stop_at_min_gain():
    """A round that saves under `dp_min_gain` of the HPWL is the last: a bar of 1 (100 %) stops after the
    first round, a bar of 0 runs all of `dp_rounds` and ends lower; both legal, neither above the input."""
    d = tiny_design(cells=400, macros=2, pads=12, util=0.7, seed=31)
    p = random_legal(d, 1)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    one, st1 = detailed_place(d, p, cells, PlacerParams(dp_rounds=6, dp_min_gain=1.0), seed=0)
    first, _ = detailed_place(d, p, cells, PlacerParams(dp_rounds=1), seed=0)
    assert np.array_equal(one.x, first.x) and np.array_equal(one.y, first.y)
    more, st0 = detailed_place(d, p, cells, PlacerParams(dp_rounds=6, dp_min_gain=0.0), seed=0)
    assert st0.hpwl_after < st1.hpwl_after <= st1.hpwl_before
    assert check_legality(d, more).legal and check_legality(d, one).legal


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_ism_counts_what_it_saves(backend):
    """ISM's members share no net, so the sum of its assignments' savings is the HPWL it saved (the
    figure the detailed placer's ISM schedule compares with reorder's), to the costs' millionths."""
    d = tiny_design(cells=400, macros=2, pads=12, util=0.6, seed=22)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    dp = DetailedPlacer(d, random_legal(d, 4), cells, 0, backend)
    for _ in range(3):
        before, gain = dp.hpwl(), dp.ism_gain
        dp.ism(32)
        assert dp.ism_gain - gain == pytest.approx(before - dp.hpwl(), abs=1e-6 * len(cells))
    assert dp.ism_gain > 0


def test_ism_trades_cells_of_different_widths_into_their_spaces():
    """Independent-set matching puts a cell in another's slot when it fits the slot's space (the slot
    cell's x to the next cell or the segment's end), so cells of different widths trade; legal, never worse."""
    d = tiny_design(cells=400, macros=2, pads=12, util=0.6, seed=21)
    p = random_legal(d, 3)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    for backend in ("numpy", "numba"):
        dp = DetailedPlacer(d, p, cells, 0, backend)
        before = dp.hpwl()
        x0, y0, w = dp.x[cells].copy(), dp.y[cells].copy(), d.width[cells]
        assert dp.ism(32) > 0
        q = dp.placement()
        assert check_legality(d, q).legal
        assert dp.hpwl() <= before + 1e-6
        moved = np.flatnonzero((dp.x[cells] != x0) | (dp.y[cells] != y0))
        # moved cells now at the place of a cell of another width (the slot's x, not pushed left)
        xn, yn = dp.x[cells], dp.y[cells]
        other_width = sum(int(np.any((x0 == xn[i]) & (y0 == yn[i]) & (w != w[i]))) for i in moved)
        assert other_width > 0


def test_reorder_by_rows_is_legal_lowers_hpwl_and_moves_the_same_in_any_parts():
    """The reorder (windows one after the other along a segment, the segments of a phase each on its own):
    legal and lower HPWL here; its kernel compiled by numba moves exactly as its Python source run as Python
    (its reference), the same with the segments of a phase in 1, 2 or 5 parts (threads), and its extent
    cache of large nets exactly as scanning every net."""
    import itertools

    from flow.placer.ops.reorder import PHASES, reorder_rows

    d = tiny_design(cells=400, macros=2, pads=12, util=0.7, seed=31)
    p = random_legal(d, 5)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    dp = DetailedPlacer(d, p, cells, 0, "numba")
    before = dp.hpwl()
    assert dp.reorder(4) > 0
    assert check_legality(d, dp.placement()).legal
    assert dp.hpwl() < before
    perms = np.array(list(itertools.permutations(range(3))), np.int64)
    order, s_sorted, _, _, _ = dp._rows()
    phase = (dp.seg.row % PHASES).astype(np.int64)
    runs = []
    # compiled and as Python; in 1, 2 and 5 parts; nets of more than 3 pins through the extent cache, and
    # every net scanned
    for fn, big, parts in ((reorder_rows, 3, 1), (reorder_rows.py_func, 3, 2), (reorder_rows, 3, 2),
                           (reorder_rows, 3, 5), (reorder_rows, 10**9, 1)):
        x, o = dp.x.copy(), order.astype(np.int64).copy()
        nl = dp.nl
        n = fn(o, s_sorted.astype(np.int64), perms, 1, x, dp.cells, dp.w, nl.pair_start, nl.pair_net, nl.pair_xmin,
               nl.pair_xmax, nl.pair_w, nl.start, nl.node, nl.ax, nl.n_nodes, big, phase, PHASES, parts)
        runs.append((n, x, o))
    assert runs[0][0] > 0
    for n, x, o in runs[1:]:
        assert n == runs[0][0] and np.array_equal(x, runs[0][1]) and np.array_equal(o, runs[0][2])
