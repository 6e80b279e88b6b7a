"""Density overflow by hand, exact bin accumulation, evaluate() keys."""

from __future__ import annotations

import numpy as np
import pytest

from flow.metrics import density_overflow, evaluate
from flow.metrics.density import bin_area_map, default_bins

# rows: 2 x height 10, 20 sites -> core (0, 0, 20, 20); 2 x 2 bins of area 100
NODES = [
    ("c0", 10, 10, 0, 0),
    ("c1", 10, 10, 0, 0),  # on top of c0: bin (0, 0) holds 200
    ("f0", 10, 10, 10, 10, "N", True),  # fixed, fills bin (1, 1)
    ("c2", 5, 10, 12.5, 10),  # in bin (1, 1): no capacity left
    ("p0", 1, 1, -3, -3, "N", True),  # pad: ignored
]


def test_overflow_by_hand(make_design):
    d = make_design(NODES, [(1.0, [("c0", 0, 0), ("p0", 0, 0)])], rows=2, sites=20)
    assert density_overflow(d, bins=2) == pytest.approx((100 + 50) / 250)
    assert density_overflow(d, bins=2, target=0.5) == pytest.approx((150 + 50) / 250)
    assert density_overflow(d, bins=1) == 0.0  # one bin: movable 250 <= capacity 400 - 100


def test_bin_area_map_is_exact(make_design):
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-5, 95, 500), rng.uniform(-5, 95, 500)
    w, h = rng.uniform(0, 30, 500), rng.uniform(0, 30, 500)
    m = bin_area_map(x, y, w, h, (0.0, 0.0, 100.0, 100.0), 7, 5)
    inside = (np.clip(x + w, 0, 100) - np.clip(x, 0, 100)) * (np.clip(y + h, 0, 100) - np.clip(y, 0, 100))
    assert m.sum() == pytest.approx(inside.sum())
    # one rectangle by hand: [10, 30] x [0, 20] on 7 x 5 bins of 100/7 x 20
    one = bin_area_map(np.array([10.0]), np.array([0.0]), np.array([20.0]), np.array([20.0]), (0, 0, 100, 100), 7, 5)
    bw = 100 / 7
    np.testing.assert_allclose(one[:, 0], [(bw - 10) * 20, bw * 20, (30 - 2 * bw) * 20, 0, 0, 0, 0])
    assert one[:, 1:].sum() == 0


def test_evaluate_keys(make_design, ibm01):
    d = make_design(NODES, [(2.0, [("c0", 0, 0), ("p0", 0, 0)])], rows=2, sites=20)
    m = evaluate(d, bins=2, reference=d.placement)
    for k in ("hpwl", "hpwl_weighted", "macro_hpwl", "legal", "violations", "macro_overlap_area",
              "displacement_total", "displacement_max", "density_overflow", "num_nodes"):
        assert k in m
    assert m["hpwl"] == pytest.approx(7.5 + 7.5)  # c0 centre (5, 5), pad centre (-2.5, -2.5)
    assert m["hpwl_weighted"] == pytest.approx(2 * m["hpwl"])
    assert m["legal"] is False and m["violations"]["cell_cell_overlaps"] == 1  # c0-c1; c2 on fixed f0 is cell-macro
    assert m["violations"]["cell_macro_overlaps"] == 1
    assert m["displacement_total"] == 0.0
    assert m["density_overflow"] == pytest.approx(0.6)
    assert default_bins(ibm01) == 128 and evaluate(ibm01)["density_bins"] == 128
