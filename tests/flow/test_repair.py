"""The finalize stage's repair policy (flow.stages.repair) on the generated design's legal reference:
cell-level illegality is repaired (macros and fixed objects untouched), the rest fails with the reason."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from flow.bookshelf import read_placement
from flow.errors import PlacementError
from flow.metrics import check_legality, hpwl
from flow.stages.repair import REPAIRABLE, repair


@pytest.fixture
def legal(gen_design, ref_pl):
    """The design placed at its hidden legal reference (its own .pl, so fixed nodes compare equal)."""
    d = gen_design.with_placement(read_placement(ref_pl, gen_design))
    assert check_legality(d, d.placement).legal
    return d


def _cell_on_macro(d):
    p = d.placement.copy()
    c = np.flatnonzero(d.cell_mask & d.movable)[:3]
    m = np.flatnonzero(d.macro_mask)[0]
    p.x[c], p.y[c] = p.x[m] + np.arange(3) * 2.0, p.y[m]
    return p, c


def test_cells_on_a_macro_are_repaired_and_reported(legal):
    d = legal
    p, c = _cell_on_macro(d)
    found = check_legality(d, p).found()
    assert found.get("cell_macro_overlaps")
    out, rep = repair(d, p, found, seed=0)
    assert check_legality(d, out).legal
    mac = d.macro_mask | d.fixed
    assert np.array_equal(out.x[mac], p.x[mac]) and np.array_equal(out.y[mac], p.y[mac])
    assert rep["macros_moved"] == 0 and 3 <= rep["legalizer"]["cells_moved"] <= rep["cells_moved"]
    # only the legalizer's cells go through detailed placement: every other cell keeps its position
    assert rep["detailed"]["cells_moved"] <= rep["legalizer"]["cells_moved"]
    assert rep["displacement_max"] > 0 and rep["displacement_total"] >= rep["displacement_max"]
    assert {"hpwl_before", "hpwl_after", "method"} <= set(rep)


def test_cells_off_the_site_grid_are_repaired(legal):
    d = legal
    p = d.placement.copy()
    c = np.flatnonzero(d.cell_mask & d.movable)[::7]
    p.x[c] += 0.4
    p.y[c] += 3.0
    found = check_legality(d, p).found()
    assert found.get("cells_off_row") or found.get("cells_off_site")
    out, rep = repair(d, p, found, seed=0)
    assert check_legality(d, out).legal and rep["legalizer"]["cells_moved"] >= len(c)


def test_a_fixed_macro_moved_is_not_repaired(legal):
    d = legal
    m = np.flatnonzero(d.macro_mask)[0]
    p = d.placement.copy()
    p.fixed_flag[m] = True
    d = d.with_placement(p)  # that macro is now fixed where the design has it
    moved = p.copy()
    moved.x[m] += 5.0
    found = check_legality(d, moved).found()
    assert found.get("fixed_moved")
    with pytest.raises(PlacementError, match="not repairable.*fixed_moved.*DREAMPlace's log: X"):
        repair(d, moved, found, seed=0, evidence="DREAMPlace's log: X")


def test_overlapping_or_outside_macros_are_not_repaired(legal):
    d = legal
    a, b = np.flatnonzero(d.macro_mask & d.movable)[:2]
    p = d.placement.copy()
    p.x[b], p.y[b] = p.x[a], p.y[a]
    found = check_legality(d, p).found()
    with pytest.raises(PlacementError, match="macro_macro_overlaps"):
        repair(d, p, found, seed=0)
    q = d.placement.copy()
    q.x[a] = d.core[2] - 1.0  # reaches past the right edge of the core
    with pytest.raises(PlacementError, match="macros_outside_core"):
        repair(d, q, check_legality(d, q).found(), seed=0)


def test_a_placers_own_macros_are_legalized_first(legal):
    """macros=True (a mixed-size method): overlapping and outside macros go through the macro legalizer,
    then the cells; the report says how far the macros moved."""
    d = legal
    a, b, c = np.flatnonzero(d.macro_mask & d.movable)[:3]
    p = d.placement.copy()
    p.x[b], p.y[b] = p.x[a] + 1.0, p.y[a]
    p.x[c] = d.core[2] - 1.0  # c reaches past the right edge of the core
    found = check_legality(d, p).found()
    assert found.get("macro_macro_overlaps") and found.get("outside_core")
    out, rep = repair(d, p, found, seed=0, macros=True)
    assert check_legality(d, out).legal
    assert rep["macros_moved"] >= 2 and rep["macro_displacement_max"] > 0 and "macro legalizer" in rep["method"]
    assert rep["hpwl_before"] == pytest.approx(hpwl(d, p))


def test_no_room_for_the_cells_fails_naming_the_legalizer(legal):
    c = legal.cell_mask & legal.movable
    d = replace(legal, width=np.where(c, legal.width * 3, legal.width))  # 3x the cells: more than the rows hold
    found = check_legality(d, d.placement).found()
    assert found["cell_cell_overlaps"] and not set(found) - set(REPAIRABLE)  # all of a kind it repairs
    with pytest.raises(PlacementError, match="cell legalizer cannot repair it.*exceeds the free row length"):
        repair(d, d.placement, found, seed=0)
