"""HPWL: hand-computed values on a tiny design; ICCAD04 ibm01 against a plain loop and DREAMPlace's reference."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from flow.design import ORIENTATIONS
from flow.metrics import hpwl, macro_hpwl, net_hpwl
from tests.conftest import REFERENCE

# (name, w, h, x, y, orient, terminal); rows: 4 x height 10, 100 sites -> core (0, 0, 100, 40)
NODES = [
    ("a", 4, 10, 0, 0, "N"),
    ("c", 4, 10, 20, 10, "FS"),
    ("d", 2, 10, 30, 20, "W"),  # footprint 10 x 2
    ("m", 20, 30, 40, 0, "E"),  # macro, footprint 30 x 20
    ("p", 1, 1, -5, 50, "N", True),  # pad outside the core
]
NETS = [
    (1.0, [("a", 1, 1), ("c", 1, 2)]),  # a (3, 6); c centre (22, 15) + FS (1, -2) = (23, 13): 20 + 7
    (2.0, [("m", 5, 10), ("p", 0, 0), ("a", 0, 0)]),  # m (55, 10) + E (10, -5); p (-4.5, 50.5); a (2, 5): 69.5 + 45.5
    (3.0, [("a", 0, 0)]),  # one pin: 0
    (0.5, [("c", 0, 0), ("a", -1, 0)]),  # (22, 15), (1, 5): 21 + 10
    (1.0, [("d", 1, 3), ("a", 0, 0)]),  # d centre (35, 21) + W (-3, 1) = (32, 22); (2, 5): 30 + 17
]


def test_tiny_design_by_hand(make_design):
    d = make_design(NODES, NETS)
    assert list(d.kind) == [0, 0, 0, 1, 2]
    np.testing.assert_allclose(net_hpwl(d), [27.0, 115.0, 0.0, 31.0, 47.0])
    assert hpwl(d) == pytest.approx(220.0)
    assert hpwl(d, weighted=True) == pytest.approx(27 + 230 + 0 + 15.5 + 47)
    assert macro_hpwl(d) == pytest.approx(115.0)  # only net 1 has >= 2 macro / pad pins


def _rotate(dx: float, dy: float, orient: str) -> tuple[float, float]:
    """Independent orientation rule: E/S/W = 1/2/3 clockwise quarter turns, F* = mirror in x after that."""
    base = orient[-1]
    turns = "NESW".index(base)
    for _ in range(turns):
        dx, dy = dy, -dx
    if orient.startswith("F"):
        dx = -dx
    return dx, dy


def _loop_hpwl(d, p) -> float:
    """A plain Python loop over nets and pins."""
    total = 0.0
    start, node, ddx, ddy = d.net_start.tolist(), d.pin_node.tolist(), d.pin_dx.tolist(), d.pin_dy.tolist()
    xs, ys, ors = p.x.tolist(), p.y.tolist(), p.orient.tolist()
    ws, hs = d.width.tolist(), d.height.tolist()
    for i in range(d.num_nets):
        if start[i + 1] - start[i] < 2:
            continue
        px, py = [], []
        for k in range(start[i], start[i + 1]):
            n = node[k]
            o = ORIENTATIONS[ors[n]]
            w, h = (hs[n], ws[n]) if o in ("E", "W", "FE", "FW") else (ws[n], hs[n])
            dx, dy = _rotate(ddx[k], ddy[k], o)
            px.append(xs[n] + w / 2 + dx)
            py.append(ys[n] + h / 2 + dy)
        total += max(px) - min(px) + max(py) - min(py)
    return total


def test_ibm01_against_loop_with_orientations(ibm01):
    p = ibm01.placement  # the original .pl carries all eight orientations
    assert len(np.unique(p.orient)) == 8
    assert hpwl(ibm01) == pytest.approx(_loop_hpwl(ibm01, p), rel=1e-12)


def test_ibm01_dreamplace_reference(ibm01):
    from flow.bookshelf import read_placement

    pl = REFERENCE / "dreamplace-iccad04" / "ibm01.final.pl"
    if not pl.exists():
        pytest.skip(f"{pl} not available")
    with open(REFERENCE / "dreamplace-iccad04" / "reference.csv") as fh:
        row = next(r for r in csv.DictReader(fh) if r["design"] == "ibm01" and r["run"] == "mixed_size")
    p = read_placement(pl, ibm01)
    got = hpwl(ibm01, p)
    assert got == pytest.approx(float(row["hpwl_exact"]), abs=0.1)
    assert got == pytest.approx(2247124.2, abs=0.1)
    assert got == pytest.approx(_loop_hpwl(ibm01, p), rel=1e-12)
