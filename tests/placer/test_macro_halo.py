"""The macro halo of global placement: the fixed macros' density footprint grown by a fraction of a bin."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

from flow.metrics import hpwl
from flow.placer import PlacerParams
from flow.placer.api import legalize_best
from flow.placer.global_place import GlobalPlacer, global_place, grow_boxes
from tests.conftest import REFERENCE, bench_aux
from tests.placer.tiny import tiny_design

CPU = torch.device("cpu")


def test_grow_boxes_grows_the_boxes_that_reach_into_the_core():
    core = (0.0, 0.0, 100.0, 50.0)
    boxes = np.array([[10, 10, 20, 20], [-5, 10, 0, 20], [90, 40, 120, 60], [0, 50, 10, 55]], float)
    grown = grow_boxes(boxes, core, 2.0, 1.0)
    # the pad left of the core and the one on its top edge are dropped; the others grow
    assert grown.tolist() == [[8, 9, 22, 21], [88, 39, 122, 61]]
    assert grow_boxes(np.zeros((0, 4)), core, 1.0, 1.0).shape == (0, 4)


def _on_macros(design, placement, cells: np.ndarray) -> float:
    """Cell area lying on the design's macros."""
    m = np.flatnonzero(design.macro_mask)
    x0, y0 = placement.x[cells, None], placement.y[cells, None]
    x1, y1 = x0 + design.width[cells, None], y0 + design.height[cells, None]
    mx0, my0 = placement.x[m], placement.y[m]
    mx1, my1 = mx0 + design.width[m], my0 + design.height[m]
    ox = np.clip(np.minimum(x1, mx1) - np.maximum(x0, mx0), 0, None)
    oy = np.clip(np.minimum(y1, my1) - np.maximum(y0, my0), 0, None)
    return float((ox * oy).sum())


def test_halo_keeps_cells_off_the_macros_of_ibm01():
    """ibm01 with DREAMPlace's macros: without a halo 2.2 % of the cell area lies on macros after global
    placement and legalization adds 9.7 % HPWL; with the default halo both fall."""
    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    macros_pl = REFERENCE / "dreamplace-iccad04" / "ibm01.macros.pl"
    if not macros_pl.exists():
        pytest.skip("DREAMPlace reference not available")
    from flow.bookshelf import read_design, read_placement

    d = read_design(aux)
    p = d.placement.copy()
    m = d.macro_mask
    ref = read_placement(macros_pl, d, require_all=False)
    p.x[m], p.y[m], p.orient[m], p.fixed_flag[m] = ref.x[m], ref.y[m], ref.orient[m], True
    d = d.with_placement(p)
    cells_mask = d.cell_mask & d.movable
    cells = np.flatnonzero(cells_mask)
    area = float((d.width[cells] * d.height[cells]).sum())
    seen = {}
    for halo in (0.0, PlacerParams().macro_halo):
        params = PlacerParams(macro_halo=halo)
        gp = global_place(d, p, cells_mask, params, seed=0, device=CPU)
        q = p.copy()
        q.x[gp.mov_idx], q.y[gp.mov_idx] = gp.x, gp.y
        _, h_lg, _ = legalize_best(d, q, cells, params)
        seen[halo] = (_on_macros(d, q, cells) / area, h_lg / hpwl(d, q) - 1)
    (on0, loss0), (on1, loss1) = seen[0.0], seen[PlacerParams().macro_halo]
    assert on0 > 0.015 and on1 < 0.5 * on0
    assert loss1 < 0.6 * loss0


def test_halo_is_dropped_with_a_warning_when_it_leaves_no_room(caplog):
    d = tiny_design(cells=400, macros=2, util=0.6, seed=3)
    movable = d.cell_mask & d.movable
    pl = d.placement
    free = d.core[2] * d.core[3] - float((d.width[d.macro_mask] * d.height[d.macro_mask]).sum())
    fill = float((d.width[movable] * d.height[movable]).sum()) / free
    params = PlacerParams(target_density=fill * 1.002, macro_halo=1.0)
    with caplog.at_level(logging.WARNING, logger="flow.placer"):
        gp = GlobalPlacer(d, pl, movable, params, seed=0, device=CPU)
    assert "halo" in caplog.text and "without it" in caplog.text
    assert gp.dens.fixed_map.sum() == pytest.approx(d.core[2] * d.core[3] - free)
    with caplog.at_level(logging.WARNING, logger="flow.placer"):
        caplog.clear()
        GlobalPlacer(d, pl, movable, PlacerParams(target_density=fill * 1.2, macro_halo=1.0), seed=0, device=CPU)
    assert "halo" not in caplog.text
