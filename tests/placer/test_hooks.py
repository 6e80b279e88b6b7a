"""The global placer's hook API (what MacroDiff+ uses): select, positions / move, sizes, on_step pulls,
and a second leg from a spread placement."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flow.errors import FlowError
from flow.placer import PlacerParams
from flow.placer.global_place import GlobalPlacer, second_leg
from tests.placer.tiny import tiny_design

CPU = torch.device("cpu")


def _setup():
    d = tiny_design(cells=300, macros=3, pads=12, util=0.6, seed=4)
    movable = (d.cell_mask | d.macro_mask) & d.movable
    gp = GlobalPlacer(d, d.placement.copy(), movable, PlacerParams(max_iterations=80), seed=0, device=CPU)
    return d, movable, gp


def test_select_refuses_a_node_that_does_not_move():
    d, movable, gp = _setup()
    fixed = int(np.flatnonzero(~movable)[0])
    with pytest.raises(FlowError, match=f"node {fixed} is not movable"):
        gp.select([fixed])


def test_move_positions_and_sizes():
    d, movable, gp = _setup()
    macros = np.flatnonzero(d.macro_mask & d.movable)
    sel = gp.select(macros)
    xl, yl, xh, yh = d.core
    cx, cy = np.full(len(macros), 0.5 * (xl + xh)), np.full(len(macros), 0.25 * (yl + yh) + 0.75 * yl)
    gp.move(sel, cx, cy)
    size = gp.sizes(sel)
    assert np.allclose(size, np.stack([d.width[macros], d.height[macros]]))
    got = gp.positions(sel)
    lo_y = yl + 0.5 * size[1]
    assert np.allclose(got[0], cx, atol=1e-3) and np.allclose(got[1], np.maximum(cy, lo_y), atol=1e-3)


def test_a_full_pull_pins_the_nodes_and_a_goal_may_be_a_function():
    d, movable, gp = _setup()
    macros = np.flatnonzero(d.macro_mask & d.movable)
    sel = gp.select(macros)
    start = gp.positions(sel)
    goal = torch.as_tensor(start, dtype=gp.dtype)
    seen = []

    def hook(step):
        step.pull(sel, goal, 1.0)  # pinned where they started
        step.pull(sel, lambda c: c, 0.5)  # a function of the centres: here, no move
        seen.append(step.iteration)

    ran = gp.run(40, on_step=hook)
    assert seen == list(range(1, ran + 1))
    assert np.allclose(gp.positions(sel), start, atol=1e-3)
    assert gp.iterations == ran and gp.density_weight > 0 and 0 <= gp.overflow <= 1


def test_second_leg_goes_on_from_the_given_positions():
    d, movable, gp = _setup()
    gp.run(80)
    res = gp.result()
    p = d.placement.copy()
    p.x[res.mov_idx], p.y[res.mov_idx] = res.x, res.y
    leg = second_leg(d, p, movable, PlacerParams(max_iterations=20), seed=0, device=CPU,
                     density_weight=gp.density_weight)
    assert leg.density_weight == pytest.approx(gp.density_weight)
    sel = leg.select(np.flatnonzero(movable))
    assert np.allclose(leg.positions(sel)[0], p.x[movable] + 0.5 * d.width[movable], atol=1e-2)


def test_a_hook_may_end_the_leg():
    d, movable, gp = _setup()

    def stop_at_5(ctrl):
        if ctrl.iteration == 5:
            ctrl.stop()

    assert gp.run(50, on_step=stop_at_5) == 5
    assert gp.iterations == 5
    assert gp.run(3) == 3  # the next leg goes on from there


def test_inflate_grows_the_density_area_the_fillers_give_back():
    d, movable, gp = _setup()
    gp.run(20)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    sel = gp.select(cells)
    total, spare = float(gp.area_all.sum()), gp.spare_area
    ratio = np.where(np.arange(len(cells)) % 2 == 0, 2.0, 1.0)
    grown = gp.inflate(sel, ratio)
    assert grown == pytest.approx(float((d.width[cells] * d.height[cells])[::2].sum()), rel=1e-6)
    assert float(gp.area_all.sum()) == pytest.approx(total, rel=1e-6)  # the total charge stays
    assert gp.spare_area == pytest.approx(spare - grown, rel=1e-6)
    assert np.allclose(gp.sizes(sel), np.stack([d.width[cells], d.height[cells]]))  # the real sizes stay
    before = gp.overflow
    gp.run(5)
    assert gp.overflow >= 0 and np.isfinite(before)
    ratio_again = np.full(len(cells), 1.5)
    assert gp.inflate(sel, ratio_again) == pytest.approx(0.5 * float((gp.area_all[sel.index]).sum()) / 1.5, rel=1e-6)


def test_stall_restart_drops_the_momentum_and_still_converges():
    d = tiny_design(cells=300, macros=3, pads=12, util=0.6, seed=4)
    movable = (d.cell_mask | d.macro_mask) & d.movable
    gp = GlobalPlacer(d, d.placement.copy(), movable, PlacerParams(max_iterations=600, stall_restart=1), seed=0,
                      device=CPU)
    gp.run(600)
    assert gp.restarts > 0 and gp.converged
    plain = GlobalPlacer(d, d.placement.copy(), movable, PlacerParams(max_iterations=600), seed=0, device=CPU)
    plain.run(600)
    assert plain.restarts == 0
