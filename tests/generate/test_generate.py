"""Generated designs: determinism, a legal reference, ISPD2005-like nets, round trip, --like, CLI."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from click.testing import CliRunner

from flow.bookshelf import read_design, read_placement
from flow.errors import FlowError
from flow.generate import generate_design, write_generated
from flow.metrics import check_legality, hpwl
from tests.conftest import bench_aux
from tests.generate.legal import violations

ARRAYS = ("node_names", "width", "height", "terminal", "terminal_ni", "net_names", "net_start", "pin_node",
          "pin_dx", "pin_dy", "pin_dir", "net_weight")
ROW_ARRAYS = ("y", "height", "site_width", "site_spacing", "x0", "num_sites", "orient")


@pytest.fixture(scope="module")
def small():
    return generate_design(cells=2000, macros=10, pads=40, seed=7)


def _same(a, b) -> None:
    for k in ARRAYS:
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    for k in ROW_ARRAYS:
        assert np.array_equal(getattr(a.rows, k), getattr(b.rows, k)), k
    for k in ("x", "y", "orient", "fixed_flag"):
        assert np.array_equal(getattr(a.placement, k), getattr(b.placement, k)), k


def test_deterministic_for_a_seed(small):
    d, r = small
    d2, r2 = generate_design(cells=2000, macros=10, pads=40, seed=7)
    _same(d, d2)
    assert np.array_equal(r.x, r2.x) and np.array_equal(r.y, r2.y)
    d3, _ = generate_design(cells=2000, macros=10, pads=40, seed=8)
    assert not np.array_equal(d.pin_node, d3.pin_node)


def test_small_design_is_fast():
    t = time.perf_counter()
    generate_design(seed=1)
    assert time.perf_counter() - t < 2.0


def test_reference_is_legal(small):
    d, r = small
    assert (d.kind == 1).sum() == 10 and (d.kind == 2).sum() == 40 and (d.kind == 0).sum() == 2000
    assert violations(d, r) == {k: 0 for k in violations(d, r)}
    rep = check_legality(d, r)
    assert rep.legal, rep.to_dict()
    xl, yl, xh, yh = d.core
    pad = d.pad_mask
    outside = (r.x[pad] + d.width[pad] <= xl) | (r.x[pad] >= xh) | (r.y[pad] + d.height[pad] <= yl) | (r.y[pad] >= yh)
    assert outside.all()
    mac = d.macro_mask
    assert (d.height[mac] > d.rows.row_height).all()
    assert (d.width[mac] == np.round(d.width[mac])).all() and (d.height[mac] == np.round(d.height[mac])).all()
    assert ((r.y[mac] - yl) % d.rows.row_height == 0).all()


def test_start_placement_is_not_the_reference(small):
    d, r = small
    mov = d.movable
    assert mov.sum() == 2010
    assert np.array_equal(d.placement.x[~mov], r.x[~mov]) and np.array_equal(d.placement.y[~mov], r.y[~mov])
    assert not check_legality(d).legal  # everything movable piled at the core centre


def test_nets_look_like_ispd2005(small):
    d, r = small
    deg = d.net_degree
    assert d.num_nets == round(1.05 * d.num_nodes) and d.num_pins == deg.sum()
    assert deg.min() >= 2
    assert np.isin(deg, (2, 3)).mean() > 0.6
    assert deg.max() >= 30  # a tail of large nets
    per_node = np.bincount(d.pin_node, minlength=d.num_nodes)
    assert (per_node[d.macro_mask] >= 3).all()  # several pins on every macro
    assert (per_node[d.pad_mask] >= 1).sum() >= 20
    assert (per_node > 0).mean() > 0.99
    mac_pins = d.macro_mask[d.pin_node]
    hw = 0.5 * d.width[d.pin_node][mac_pins]
    assert (np.abs(d.pin_dx[mac_pins]) <= hw).all() and (np.abs(d.pin_dx[mac_pins]) > 0).any()
    # neighbourhood nets: the reference is far shorter than a random placement of the same netlist
    rng = np.random.default_rng(0)
    xl, yl, xh, yh = d.core
    rnd = r.copy()
    mov = d.movable
    rnd.x[mov] = rng.uniform(xl, xh - d.width[mov])
    rnd.y[mov] = rng.uniform(yl, yh - d.height[mov])
    assert hpwl(d, r) < 0.25 * hpwl(d, rnd)


def test_exact_counts():
    d, _ = generate_design(cells=500, macros=4, pads=10, nets=600, pins=2500, seed=3)
    assert d.num_nets == 600 and d.num_pins == 2500
    with pytest.raises(FlowError):
        generate_design(cells=100, macros=1, pads=4, nets=100, pins=150)


def test_round_trip(tmp_path, small):
    d, r = small
    aux = write_generated(tmp_path, d, r)
    back = read_design(aux)
    _same(d, back)
    ref = read_placement(tmp_path / "gen.ref.pl", back)
    assert np.array_equal(ref.x, r.x) and np.array_equal(ref.y, r.y)
    info = json.loads((tmp_path / "gen.ref.json").read_text())
    assert info["hpwl"] == pytest.approx(hpwl(back, ref), rel=1e-12)
    assert info["nets"] == d.num_nets and info["pins"] == d.num_pins
    assert info["seed"] == 7 and info["params"]["cells"] == 2000


def test_like_adaptec1():
    aux = bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")
    src = read_design(aux, allow_missing=True)
    d, r = generate_design(like=aux, nets=20000, pins=80000, seed=2)
    assert d.name == "adaptec1_like"
    for k in ("node_names", "width", "height", "terminal", "terminal_ni"):
        assert np.array_equal(getattr(d, k), getattr(src, k)), k
    for k in ROW_ARRAYS:
        assert np.array_equal(getattr(d.rows, k), getattr(src.rows, k)), k
    fx = src.fixed
    assert np.array_equal(r.x[fx], src.placement.x[fx]) and np.array_equal(r.y[fx], src.placement.y[fx])
    assert np.array_equal(d.placement.x[fx], src.placement.x[fx])
    assert d.num_nets == 20000 and d.num_pins == 80000
    assert (d.macro_mask.sum(), d.pad_mask.sum()) == (63, 480)
    assert violations(d, r) == {k: 0 for k in violations(d, r)}
    assert check_legality(d, r).legal
    per_node = np.bincount(d.pin_node, minlength=d.num_nodes)
    assert (per_node[d.macro_mask] >= 3).all()


def test_like_needs_fixed_positions():
    aux = bench_aux("ispd2005-partial/bigblue1/bigblue1.aux")
    with pytest.raises(FlowError, match="pl"):
        generate_design(like=aux, nets=1000, pins=4000)


def test_cli_generate(tmp_path):
    from flow.cli import cli

    res = CliRunner().invoke(
        cli, ["generate", "--out", str(tmp_path), "--cells", "300", "--macros", "3", "--pads", "12", "--seed", "4",
              "--name", "tiny"]
    )
    assert res.exit_code == 0, res.output
    aux = tmp_path / "tiny.aux"
    assert str(aux) in res.output and "reference HPWL" in res.output
    info = json.loads((tmp_path / "tiny.ref.json").read_text())
    assert f"{info['hpwl']:.6g}" in res.output
    d = read_design(aux)
    assert d.num_nodes == 315 and check_legality(d, read_placement(tmp_path / "tiny.ref.pl", d)).legal
    bad = CliRunner().invoke(cli, ["generate", "--out", str(tmp_path / "b"), "--cells", "50", "--nets", "10",
                                   "--pins", "5"])
    assert bad.exit_code != 0


def test_bench_measure(tmp_path):
    from flow.commands.bench import ensure_design, measure, table

    aux, info = ensure_design(tmp_path, "small", {"cells": 400, "macros": 2, "pads": 8, "seed": 0})
    assert not info["cached"]
    aux2, info2 = ensure_design(tmp_path, "small", {"cells": 400, "macros": 2, "pads": 8, "seed": 0})
    assert aux2 == aux and info2["cached"]
    m = measure(aux, repeat=1)
    assert m["nodes"] == 410 and m["split_seconds"] > 0 and m["info_seconds"] > 0 and m["peak_mb"] > 0
    assert m["hpwl"] > 0
    m["design"] = "small"
    assert "small" in table({"results": [m]})
