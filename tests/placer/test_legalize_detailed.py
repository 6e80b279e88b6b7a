"""Cell legalizer (always legal or raises) and detailed placement (never worse, stays legal)."""

from __future__ import annotations

import numpy as np
import pytest

from flow.errors import PlacementError
from flow.metrics import hpwl
from flow.metrics.legality import check_legality
from flow.placer.detailed import DetailedPlacer, detailed_place
from flow.placer.legalize import legalize_cells
from tests.placer.tiny import random_legal, tiny_design


@pytest.mark.parametrize("seed", range(6))
def test_legalizer_always_legal(seed):
    util = [0.3, 0.6, 0.85, 0.95, 0.7, 0.5][seed]
    d = tiny_design(cells=250, macros=seed % 3, pads=10, util=util, seed=seed)
    p = d.placement.copy()
    rng = np.random.default_rng(seed)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    if seed % 2:  # everything piled at one spot, some outside the core
        p.x[cells] = rng.normal(20, 5, len(cells))
        p.y[cells] = rng.normal(-5, 3, len(cells))
    res = legalize_cells(d, p, cells)
    p.x[cells], p.y[cells] = res.x, res.y
    rep = check_legality(d, p)
    assert rep.legal, rep.to_dict()["violations"]
    assert res.displacement_max >= 0


def test_legalizer_raises_when_full():
    d = tiny_design(cells=200, macros=2, util=0.6, seed=1)
    d.width[: 200] *= 3  # more cell width than row length
    cells = np.flatnonzero(d.cell_mask)
    with pytest.raises(PlacementError, match="exceeds the free row length|fits in no row"):
        legalize_cells(d, d.placement, cells)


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
    last = dp.nl.hpwl(dp.x, dp.y)
    for move in (dp.global_move, dp.global_swap, dp.ism, dp.reorder, dp.shift, dp.global_move, dp.reorder, dp.shift):
        move()
        cur = dp.nl.hpwl(dp.x, dp.y)
        assert cur <= last + 1e-6, move.__name__
        q = dp.placement()
        assert check_legality(d, q).legal, move.__name__
        last = cur
    q, st = detailed_place(d, p, cells, rounds=2, seed=seed)
    assert hpwl(d, q) < h0
    assert check_legality(d, q).legal
    assert st.hpwl_after <= st.hpwl_before


def test_ism_trades_cells_of_different_widths_into_their_spaces():
    """Independent-set matching puts a cell in another's slot when it fits the slot's space (the slot
    cell's x to the next cell or the segment's end), so cells of different widths trade; legal, never worse."""
    d = tiny_design(cells=400, macros=2, pads=12, util=0.6, seed=21)
    p = random_legal(d, 3)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    for kernels in ("torch", "numba"):
        dp = DetailedPlacer(d, p, cells, 0, kernels)
        before = dp.nl.hpwl(dp.x, dp.y)
        x0, y0, w = dp.x[cells].copy(), dp.y[cells].copy(), d.width[cells]
        assert dp.ism(32) > 0
        q = dp.placement()
        assert check_legality(d, q).legal
        assert dp.nl.hpwl(dp.x, dp.y) <= before + 1e-6
        moved = np.flatnonzero((dp.x[cells] != x0) | (dp.y[cells] != y0))
        # moved cells now at the place of a cell of another width (the slot's x, not pushed left)
        xn, yn = dp.x[cells], dp.y[cells]
        other_width = sum(int(np.any((x0 == xn[i]) & (y0 == yn[i]) & (w != w[i]))) for i in moved)
        assert other_width > 0
