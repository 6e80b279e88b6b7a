"""RUDY congestion: a hand-computed case, the contest metrics, every place a user looks (flow eval,
metrics.json), the speed path's shape, and agreement with DREAMPlace's own RUDY operator where installed."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from flow.metrics.congestion import (
    TOLERANCE,
    ace_key,
    congestion,
    congestion_maps,
    congestion_metrics,
    rudy_demand,
    wiring_weight,
)


def _two_pin(make_design, macro: bool = False):
    # core 0..100 x 0..40 (4 rows of 10, 100 sites); pins at the centres of two 2x2 cells: (10, 11) and (60, 31)
    nodes = [("a", 2, 2, 9, 10), ("b", 2, 2, 59, 30)]
    if macro:
        nodes.append(("m", 50, 20, 50, 20))  # covers g-cell (1, 1) of a 2 x 2 grid exactly
    return make_design(nodes, [(1.0, [("a", 0, 0), ("b", 0, 0)])])


def test_hand_computed_two_pin_net(make_design):
    d = _two_pin(make_design)
    m = congestion_maps(d, bins=2, tracks=10.0, macro_blockage=0.5)  # 1 track per unit each way (rows of 10)
    # box x 10..60, y 11..31; g-cells 50 x 20: x overlaps 40 / 10, y overlaps (0..20) 9, (20..40) 11
    w, h = 50 + TOLERANCE, 20 + TOLERANCE
    ox, oy = np.array([40, 10 + TOLERANCE]), np.array([9, 11 + TOLERANCE])
    cap = 50 * 20 * 1.0
    assert np.allclose(m.horizontal, np.outer(ox, oy) / h / cap)
    assert np.allclose(m.vertical, np.outer(ox, oy) / w / cap)
    assert np.allclose(m.horizontal.sum() * cap, w, rtol=1e-9)  # the net's whole horizontal wire: its width
    assert np.allclose(m.congestion, np.maximum(m.horizontal, m.vertical))
    assert m.pin_density.sum() * 50 * 20 == 2


def test_a_macro_blocks_its_share_of_capacity(make_design):
    free = congestion_maps(_two_pin(make_design), bins=2, tracks=10.0, macro_blockage=0.5)
    blocked = congestion_maps(_two_pin(make_design, macro=True), bins=2, tracks=10.0, macro_blockage=0.5)
    assert np.allclose(blocked.capacity[1, 1], 0.5 * free.capacity[1, 1])
    assert np.allclose(blocked.capacity[0, 0], free.capacity[0, 0])
    assert blocked.congestion[1, 1] == pytest.approx(2 * free.congestion[1, 1])


def test_contest_metrics():
    from flow.metrics.congestion import CongestionMaps

    h = np.arange(100, dtype=float).reshape(10, 10) / 50.0  # 0 .. 1.98
    maps = CongestionMaps(h, h * 0.5, h, np.ones((10, 10)), np.ones((10, 10)), (0, 0, 1, 1), 20.0, 0.5)
    m = congestion_metrics(maps)
    assert m["peak"] == pytest.approx(1.98)
    assert m[ace_key(1)] == pytest.approx(1.98)  # 1 % of 100 g-cells: the top one
    assert m[ace_key(10)] == pytest.approx(np.mean(np.arange(90, 100)) / 50.0)
    assert m[ace_key(0.5)] == pytest.approx(1.98) and ace_key(0.5) == "ace_0_5"
    assert m["overflow_gcells_pct"] == pytest.approx(49.0)  # 51/50 .. 99/50 are above 1
    excess = np.clip(h - 1, 0, None).sum()
    assert m["overflow"] == pytest.approx(excess / (1.5 * h.sum()))
    assert m["pin_density_peak"] == pytest.approx(1.0)


def test_wiring_weights_follow_risa():
    assert list(wiring_weight(np.array([2, 3, 4, 10, 11, 45, 46, 1000]))) == pytest.approx(
        [1.0, 1.0, 1.0828, 1.4493, 1.6899, 2.6625, 2.7933, 2.7933])


def test_ibm01_in_eval_and_metrics(ibm01):
    c = congestion(ibm01)
    assert 0 < c["ace_10"] <= c["ace_5"] <= c["ace_2"] <= c["ace_1"] <= c["ace_0_5"] <= c["peak"]
    assert c["gcells"] == 64 and 0 <= c["overflow"] < 1
    from flow.metrics import evaluate

    assert evaluate(ibm01)["congestion"] == pytest.approx(c)


def test_flow_eval_prints_congestion(ibm01_aux):
    from click.testing import CliRunner

    from flow.cli import cli

    r = CliRunner().invoke(cli, ["eval", str(ibm01_aux), str(ibm01_aux.with_suffix(".pl")), "--no-fail",
                                 "--tracks", "10"])
    assert r.exit_code == 0, r.output
    assert "congestion (RUDY)    ACE(10%)" in r.output and "peak" in r.output and "10 tracks" in r.output


def _dreamplace_rudy():
    root = os.environ.get("DREAMPLACE_ROOT") or str(Path(__file__).resolve().parents[2] / "third_party" / "dreamplace"
                                                   / "install")
    if not (Path(root) / "dreamplace").is_dir():
        pytest.skip("DREAMPlace not installed (DREAMPLACE_ROOT): its RUDY operator cannot be compared")
    sys.path.insert(0, root)
    try:
        import dreamplace.ops.rudy.rudy_cpp as rudy_cpp  # noqa: F401
        from dreamplace.ops.rudy.rudy import Rudy
    except ImportError as exc:
        pytest.skip(f"DREAMPlace's RUDY operator does not import here ({exc})")
    return Rudy


@pytest.mark.parametrize("which", ["ibm01", "adaptec1_like"])
def test_agrees_with_dreamplaces_rudy_operator(which, ibm01, tmp_path):
    """Parameters map as (dreamplace/ops/rudy/rudy.py at the pinned commit: Rudy(netpin_start, flat_netpin,
    net_weights, xl, xh, yl, yh, num_bins_x, num_bins_y, unit_horizontal_capacity, unit_vertical_capacity,
    deterministic_flag)): num_bins_x/y = bins, unit_*_capacity = tracks / row height, net weights 1, no
    macro blockage (DREAMPlace's operator has none); its CPU kernel measures bins from the origin, so the
    core is shifted to (0, 0) first."""
    import torch

    Rudy = _dreamplace_rudy()
    if which == "ibm01":
        d = ibm01
    else:
        from flow.generate import generate_design
        from tests.conftest import bench_aux

        d, _ = generate_design(like=bench_aux("ispd2005-partial/adaptec1/adaptec1.aux"), seed=0)
    from flow.metrics.hpwl import pin_positions

    px, py = pin_positions(d)
    xl, yl, xh, yh = d.core
    px, py = px - xl, py - yl
    start, pins = _nets_with_area(px, py, d.net_start)
    nb, tracks = 64, 20.0
    unit = tracks / d.rows.row_height
    op = Rudy(torch.from_numpy(start.astype(np.int32)), torch.from_numpy(pins.astype(np.int32)),
              torch.ones(len(start) - 1, dtype=torch.float64), 0.0, xh - xl, 0.0, yh - yl, nb, nb, unit, unit,
              1)  # deterministic_flag
    theirs = op(torch.from_numpy(np.concatenate([px, py]))).numpy()
    h, v = rudy_demand(px[pins], py[pins], start, (0.0, 0.0, xh - xl, yh - yl), nb, nb)
    area = (xh - xl) * (yh - yl) / nb**2
    ours = np.maximum(h, v) / (unit * area)
    # ours divides by the extent + 1e-6 (TOLERANCE), DREAMPlace's by the extent + machine epsilon
    assert np.allclose(ours, theirs, rtol=1e-5, atol=1e-9)


def _nets_with_area(px: np.ndarray, py: np.ndarray, net_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The CSR (start, pin ids) of the nets whose pins span a box of positive width and height: a net whose
    pins line up exactly has no demand across it in DREAMPlace's operator (its overlap with every bin is 0),
    where ours counts the straight wire (its extent + TOLERANCE), so those nets are left out of the match."""
    s = net_start[:-1]
    live = np.diff(net_start) >= 1
    wide = np.zeros(len(s), bool)
    ss = s[live]
    wide[live] = ((np.maximum.reduceat(px, ss) > np.minimum.reduceat(px, ss))
                  & (np.maximum.reduceat(py, ss) > np.minimum.reduceat(py, ss)))
    deg = np.diff(net_start)[wide]
    pins = np.flatnonzero(np.repeat(wide, np.diff(net_start)))
    return np.concatenate([[0], np.cumsum(deg)]), pins


def test_table_has_a_congestion_column_and_the_report_a_map(tmp_path):
    """`flow table --metrics hpwl,congestion`: top-10 % ACE mean and std per method in table.csv and
    table.md; metrics.json carries the figures; `flow report` shows the map beside the placement."""
    from click.testing import CliRunner

    from flow.cli import cli
    from flow.generate import generate_design, write_generated

    d, ref = generate_design(cells=500, macros=4, pads=16, seed=2, name="cong")
    aux = write_generated(tmp_path / "design", d, ref)
    params = '{"detailed": false}'
    r = CliRunner().invoke(cli, ["table", "--designs", str(aux), "--methods", "random,initial", "--seeds", "2",
                                 "--placer", "builtin", "--device", "cpu", "--no-plots", "--no-progress",
                                 "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "t.csv"),
                                 "--metrics", "hpwl,congestion", "--placer-params", params])
    assert r.exit_code == 0, r.output
    import json

    import pandas as pd

    summary = pd.read_csv(tmp_path / "t.csv")
    assert (summary["ace_10_mean"] > 0).all() and summary["ace_10_std"].notna().all()
    md = (tmp_path / "t.md").read_text()
    assert "## Congestion: top-10 % ACE" in md and "| cong |" in md
    met = json.loads((tmp_path / "runs" / "cong" / "random" / "seed0" / "metrics.json").read_text())
    assert set(met["congestion"]) >= {"ace_0_5", "ace_1", "ace_2", "ace_5", "ace_10", "peak", "overflow"}
    r = CliRunner().invoke(cli, ["report", str(tmp_path / "t.csv"), "--runs", str(tmp_path / "runs"),
                                 "--out", str(tmp_path / "r.html")])
    assert r.exit_code == 0, r.output
    html = (tmp_path / "r.html").read_text()
    assert html.count('alt="RUDY congestion of cong') == 2 and "top-10 % ACE" in html
    bad = CliRunner().invoke(cli, ["table", "--designs", str(aux), "--methods", "random", "--metrics", "timing",
                                   "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "t2.csv")])
    assert bad.exit_code == 2 and "timing" in bad.output
