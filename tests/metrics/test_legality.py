"""Legality: hand-made violations, a brute-force cross-check, the DREAMPlace ICCAD04 results, scale."""

from __future__ import annotations

import time

import numpy as np
import pytest

from flow.errors import PlacementError
from flow.metrics import check_legality
from flow.metrics.legality import TOL
from tests.conftest import REFERENCE

# rows: 4 x height 10, 100 sites of 1 -> core (0, 0, 100, 40)
BASE = [
    ("c0", 4, 10, 0, 0),
    ("c1", 4, 10, 4, 0),  # abuts c0: not an overlap
    ("c2", 6, 10, 10, 10),
    ("c3", 4, 10, 32, 20),
    ("m0", 20, 20, 50, 10),  # macro (taller than a row)
    ("m1", 10, 20, 20, 20),  # macro, right edge x=30
    ("f0", 10, 10, 80, 30, "N", True),  # fixed object inside the core: blocks like a macro
    ("p0", 1, 1, -5, -5, "N", True),  # pad outside the core
]


@pytest.fixture
def base(make_design):
    return make_design(BASE, [(1.0, [("c0", 0, 0), ("m0", 0, 0), ("p0", 0, 0)])])


def _moved(d, name, x=None, y=None, orient=None):
    p = d.placement.copy()
    i = int(d.node_index([name])[0])
    if x is not None:
        p.x[i] = x
    if y is not None:
        p.y[i] = y
    if orient is not None:
        from flow.design import ORIENT_CODE

        p.orient[i] = ORIENT_CODE[orient]
    return p


def _only(rep, **expected):
    got = {k: v for k, v in rep.violations().items() if v}
    assert got == expected
    assert rep.legal is (not expected)


def test_base_is_legal(base):
    assert list(base.kind) == [0, 0, 0, 0, 1, 1, 1, 2]
    rep = check_legality(base)
    _only(rep)
    assert rep.to_dict()["legal"] is True


def test_cell_cell_overlap(base):
    rep = check_legality(base, _moved(base, "c1", x=3))
    _only(rep, cell_cell_overlaps=1)
    assert rep.cell_cell_overlap_area == pytest.approx(10.0)
    assert rep.examples["cell_cell_overlaps"][0][:2] in (["c0", "c1"], ["c1", "c0"])


def test_off_row_off_site_outside_core(base):
    _only(check_legality(base, _moved(base, "c2", y=15)), cells_off_row=1)
    _only(check_legality(base, _moved(base, "c2", x=10.5)), cells_off_site=1)
    rep = check_legality(base, _moved(base, "c2", x=98))  # 98 + 6 > 100
    _only(rep, outside_core=1, cells_off_row=1)
    assert rep.outside_core_area == pytest.approx(40.0)
    assert rep.examples["outside_core"] == ["c2"]
    _only(check_legality(base, _moved(base, "m0", y=-1)), outside_core=1)  # macros too


def test_cell_macro_and_macro_macro(base):
    rep = check_legality(base, _moved(base, "c2", x=55))
    _only(rep, cell_macro_overlaps=1)
    assert rep.cell_macro_overlap_area == pytest.approx(60.0)
    rep = check_legality(base, _moved(base, "m0", x=75, y=20))  # overlaps fixed f0 by 10 x 10
    _only(rep, macro_macro_overlaps=1)
    assert rep.macro_overlap_area == pytest.approx(100.0)
    assert rep.examples["macro_macro_overlaps"][0][2] == pytest.approx(100.0)


def test_orientation_sets_the_footprint(base):
    rep = check_legality(base, _moved(base, "m1", orient="E"))  # 20 x 10: reaches x=40, covers c3
    _only(rep, cell_macro_overlaps=1)
    assert rep.cell_macro_overlap_area == pytest.approx(40.0)


def test_fixed_moved(base):
    rep = check_legality(base, _moved(base, "f0", x=81))
    _only(rep, fixed_moved=1)
    assert rep.fixed_moved_max == pytest.approx(1.0)
    _only(check_legality(base, _moved(base, "p0", y=-6)), fixed_moved=1)


def test_fixed_fixed_overlap_is_reported_not_counted(make_design):
    d = make_design(BASE + [("f1", 10, 10, 85, 30, "N", True)], [])
    rep = check_legality(d)
    _only(rep)
    assert rep.fixed_fixed_overlaps == 1 and rep.fixed_fixed_overlap_area == pytest.approx(50.0)


def test_displacement(base):
    p = _moved(base, "c2", x=20)
    p.x[base.node_index(["m0"])[0]] += 2
    p.y[base.node_index(["m0"])[0]] += 1
    rep = check_legality(base, p, reference=base.placement)
    _only(rep)
    assert rep.displacement_total == pytest.approx(13.0)
    assert rep.displacement_max == pytest.approx(10.0)
    assert rep.macro_displacement_total == pytest.approx(3.0)
    assert rep.macro_displacement_max == pytest.approx(3.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_position(base, bad):
    with pytest.raises(PlacementError, match="'c1'"):
        check_legality(base, _moved(base, "c1", x=bad))
    with pytest.raises(PlacementError, match="reference"):
        check_legality(base, base.placement, reference=_moved(base, "m0", y=bad))


def _brute(d, p):
    """All pairs, O(n^2): (cell-cell, cell-macro, macro-macro) counts and areas; fixed-fixed excluded."""
    w, h = d.oriented_size(p.orient)
    obj = np.flatnonzero((d.kind != 2) & (w * h > 0))
    x, y, w, h = p.x[obj], p.y[obj], w[obj], h[obj]
    ox = np.minimum(x[:, None] + w[:, None], x + w) - np.maximum(x[:, None], x)
    oy = np.minimum(y[:, None] + h[:, None], y + h) - np.maximum(y[:, None], y)
    hit = np.triu((ox > TOL) & (oy > TOL), 1)
    area = np.where(hit, ox * oy, 0.0)
    macro = d.kind[obj] == 1
    fixed = d.fixed[obj]
    out = {}
    for name, sel in {
        "cc": ~macro[:, None] & ~macro,
        "cm": macro[:, None] ^ macro,
        "mm": macro[:, None] & macro & ~(fixed[:, None] & fixed),
    }.items():
        out[name] = (int((hit & sel).sum()), float((area * sel).sum()))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_overlaps_match_brute_force(make_design, seed):
    rng = np.random.default_rng(seed)
    nodes = []
    for i in range(250):  # half on rows, half anywhere
        w = float(rng.integers(1, 9))
        y = float(rng.integers(0, 8) * 10) if i % 2 else float(rng.uniform(0, 70))
        nodes.append((f"c{i}", w, 10, float(rng.integers(0, 180)), y))
    for i in range(20):
        nodes.append((f"m{i}", float(rng.uniform(10, 40)), float(rng.uniform(12, 40)),
                      float(rng.uniform(0, 160)), float(rng.uniform(0, 50)), "N", i < 5))
    d = make_design(nodes, [], rows=8, sites=200)
    rep = check_legality(d)
    b = _brute(d, d.placement)
    assert (rep.cell_cell_overlaps, rep.cell_macro_overlaps, rep.macro_macro_overlaps) == (
        b["cc"][0], b["cm"][0], b["mm"][0])
    assert rep.cell_cell_overlap_area == pytest.approx(b["cc"][1])
    assert rep.cell_macro_overlap_area == pytest.approx(b["cm"][1])
    assert rep.macro_macro_overlap_area == pytest.approx(b["mm"][1])
    assert b["cc"][0] > 10 and b["cm"][0] > 10 and b["mm"][0] > 0  # the case exercises every type
    assert not rep.legal


def _dreamplace(design_name):
    from flow.bookshelf import read_design, read_placement
    from tests.conftest import bench_aux

    pl = REFERENCE / "dreamplace-iccad04" / f"{design_name}.final.pl"
    if not pl.exists():
        pytest.skip(f"{pl} not available")
    d = read_design(bench_aux(f"iccad04/{design_name}/{design_name}.aux"))
    return d, read_placement(pl, d)


def test_dreamplace_ibm01_is_legal():
    d, p = _dreamplace("ibm01")
    rep = check_legality(d, p)
    _only(rep)
    assert rep.fixed_moved == 0 and rep.fixed_fixed_overlaps == 0


def test_dreamplace_ibm06_has_exactly_two_macro_overlaps():
    d, p = _dreamplace("ibm06")
    rep = check_legality(d, p)
    _only(rep, macro_macro_overlaps=2)
    pairs = {frozenset(e[:2]) for e in rep.examples["macro_macro_overlaps"]}
    assert pairs == {frozenset(("a4398", "a5889")), frozenset(("a16629", "a21797"))}
    assert rep.macro_overlap_area == pytest.approx(1152.0)


def test_original_ibm01_pl_is_illegal(ibm01):
    rep = check_legality(ibm01)  # the benchmark's own .pl is an overlapping initial placement
    assert not rep.legal
    assert rep.macro_macro_overlaps > 0 and rep.cell_cell_overlaps > 0


def test_scale_300k_nodes(make_synthetic):
    d = make_synthetic(300_000, macros=300)
    t = time.perf_counter()
    rep = check_legality(d)
    assert time.perf_counter() - t < 5.0
    _only(rep)
    p = d.placement.copy()
    k = np.random.default_rng(1).choice(300_000, 500, replace=False)
    p.x[k] += 0.5  # off the site grid and half a site into the neighbour (gap is one site: no overlap)
    rep = check_legality(d, p)
    _only(rep, cells_off_site=500)


def test_subrows(make_design):
    from flow.design import Rows

    d = make_design([("a", 4, 10, 18, 0), ("b", 4, 10, 38, 0), ("c", 4, 10, 52, 0), ("d", 4, 10, 57, 0),
                     ("e", 4, 10, 45, 0), ("f", 4, 10, 66, 10)], [])
    # y=0: [0, 20) and [20, 40) abut (merged), [50, 70) with site spacing 2; y=10: [0, 70)
    d.rows = Rows(
        y=np.array([0.0, 0.0, 0.0, 10.0]), height=np.full(4, 10.0), site_width=np.array([1.0, 1, 2, 1]),
        site_spacing=np.array([1.0, 1, 2, 1]), x0=np.array([20.0, 0, 50, 0]),
        num_sites=np.array([20, 20, 10, 70]), orient=np.zeros(4, np.int8), symmetry=np.array(["Y"] * 4, dtype=object),
    )
    rep = check_legality(d)
    assert d.core == (0.0, 0.0, 70.0, 20.0)
    _only(rep, cells_off_row=2, cells_off_site=1)
    assert sorted(rep.examples["cells_off_row"]) == ["b", "e"]  # past the subrow's end / in the gap
    assert rep.examples["cells_off_site"] == ["d"]  # (57 - 50) / 2 is not whole


def test_macro_off_grid_is_informational(base):
    assert check_legality(base).macros_off_grid == 0
    rep = check_legality(base, _moved(base, "m0", x=50.5, y=12))
    _only(rep)
    assert rep.macros_off_grid == 1 and rep.examples["macros_off_grid"] == ["m0"]


def test_far_away_objects(make_design):
    d = make_design([("a", 4, 10, 0, 1e15), ("b", 4, 10, 2, 1e15 + 5), ("c", 4, 10, 0, -1e14),
                     ("m", 20, 1e9, 50, -5e8), ("k", 4, 10, 60, 20)], [])
    rep = check_legality(d)
    _only(rep, outside_core=4, cells_off_row=3, cell_cell_overlaps=1, cell_macro_overlaps=1)
    assert rep.cell_cell_overlap_area == pytest.approx(2 * 5)
    assert rep.cell_macro_overlap_area == pytest.approx(40.0)  # k lies inside the tall macro m
