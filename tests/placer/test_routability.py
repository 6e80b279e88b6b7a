"""Routability-driven inflation (flow.placer.routability): DREAMPlace's area rule by hand."""

from __future__ import annotations

import numpy as np
import pytest

from flow.metrics.congestion import gcell_of
from flow.placer.routability import inflation

BOX = (0.0, 0.0, 4.0, 4.0)


def test_each_node_takes_its_centres_gcell():
    ix, iy = gcell_of(BOX, (2, 2), np.array([0.5, 3.9, 4.0, -1.0]), np.array([3.0, 0.1, 4.0, 2.0]))
    assert ix.tolist() == [0, 1, 1, 0] and iy.tolist() == [1, 0, 1, 1]


def test_inflation_by_hand():
    """Congestion c -> clamp(c ** 2, 1/2, 2): 0.5 -> 0.5, 1.5 -> 2 (capped), 1 -> 1, 3 -> 2; only the
    growth counts (2 area units asked), scaled to the budget."""
    cong = np.array([[0.5, 1.5], [1.0, 3.0]])
    cx, cy = np.array([1.0, 1.0, 3.0, 3.0]), np.array([1.0, 3.0, 1.0, 3.0])
    area = np.ones(4)
    full = inflation(cong, BOX, cx, cy, area, budget=10.0)
    assert full.ratio.tolist() == [1.0, 2.0, 1.0, 2.0]
    assert full.wanted == full.granted == 2.0
    half = inflation(cong, BOX, cx, cy, area, budget=1.0)
    assert half.ratio.tolist() == [1.0, 1.5, 1.0, 1.5] and half.granted == pytest.approx(1.0)
    steep = inflation(cong, BOX, cx, cy, area, budget=10.0, exponent=1.0, max_rate=4.0)
    assert steep.ratio.tolist() == [1.0, 1.5, 1.0, 3.0]


def test_no_congestion_no_growth():
    out = inflation(np.full((4, 4), 0.9), BOX, np.array([1.0]), np.array([2.0]), np.array([3.0]), budget=1.0)
    assert out.ratio.tolist() == [1.0] and out.wanted == 0.0
