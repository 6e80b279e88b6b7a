"""End to end: place() on small designs, determinism, mixed-size, the `flow place` CLI on ibm01."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from flow.errors import FlowError
from flow.metrics import hpwl
from flow.metrics.legality import check_legality
from flow.placer import PlacerParams, place
from tests.conftest import REFERENCE, bench_aux
from tests.placer.tiny import random_legal, tiny_design

FAST = PlacerParams(max_iterations=600, dp_rounds=2)


def test_place_beats_random_and_keeps_fixed():
    d = tiny_design(cells=500, macros=2, pads=16, util=0.6, seed=4)
    res = place(d, seed=1, device="cpu", params=FAST)
    assert res.legal and check_legality(d, res.placement).legal
    fixed = ~(d.cell_mask & d.movable)
    assert np.array_equal(res.placement.x[fixed], d.placement.x[fixed])
    assert np.array_equal(res.placement.y[fixed], d.placement.y[fixed])
    rand = [hpwl(d, random_legal(d, s)) for s in range(3)]
    assert res.hpwl < 0.6 * min(rand)
    assert abs(res.hpwl - hpwl(d, res.placement)) < 1e-6 * res.hpwl
    assert {"global", "legalize", "detailed", "total"} <= set(res.times)


def test_place_is_deterministic(tmp_path):
    d = tiny_design(cells=300, macros=1, pads=10, seed=5)
    a = place(d, seed=3, device="cpu", params=FAST, log_path=tmp_path / "a.log")
    b = place(d, seed=3, device="cpu", params=FAST)
    assert np.array_equal(a.placement.x, b.placement.x) and np.array_equal(a.placement.y, b.placement.y)
    text = (tmp_path / "a.log").read_text()
    assert "overflow" in text and "final HPWL" in text


def test_mixed_size_moves_macros_legally():
    d = tiny_design(cells=400, macros=2, pads=12, util=0.5, seed=6)
    d.terminal[d.macro_mask] = False  # macros movable
    d = d.with_placement(d.placement)
    assert (d.macro_mask & d.movable).sum() == 2
    res = place(d, mixed=True, seed=0, device="cpu", params=FAST)
    assert res.legal
    assert "legalize_macros" in res.times
    # one run: the mixed GP, the macros legalized, the cells' GP leg from their spread positions, LG
    assert "global_mixed" in res.times and "global_cells" in res.times and "legalize" in res.times


def test_warm_start_goes_on_from_the_given_cells():
    """`warm_weight`: the cells' GP starts where the placement has them (spread, from a first placement's
    global placement) at that density weight, so it needs fewer iterations than a start from the centre,
    and the result is legal; the fixed macros stay."""
    from dataclasses import replace

    d = tiny_design(cells=500, macros=2, pads=16, util=0.6, seed=4)
    cold = place(d, seed=1, device="cpu", params=FAST)
    spread = place(d, seed=1, device="cpu", params=replace(FAST, detailed=False)).placement
    warm = place(d, spread, seed=1, device="cpu", params=FAST, warm_weight=1e-2)
    assert warm.legal and "global_cells" in warm.times and "global" not in warm.times
    assert warm.iterations < cold.iterations
    fixed = ~(d.cell_mask & d.movable)
    assert np.array_equal(warm.placement.x[fixed], d.placement.x[fixed])


def test_params_round_trip_and_reject_unknown():
    p = PlacerParams(max_iterations=7)
    assert PlacerParams.from_dict(p.to_dict()) == p
    with pytest.raises(FlowError, match="unknown placer parameter"):
        PlacerParams.from_dict({"nope": 1})


def test_cli_place_ibm01_fixed_macros(tmp_path):
    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    macros_pl = REFERENCE / "dreamplace-iccad04" / "ibm01.macros.pl"
    if not macros_pl.exists():
        pytest.skip("DREAMPlace reference not available")
    from flow.bookshelf import read_design, read_placement
    from flow.cli import cli

    out = tmp_path / "ibm01.pl"
    r = CliRunner().invoke(cli, ["place", str(aux), "--fixed-macros", str(macros_pl), "--seed", "1", "--out", str(out),
                                 "--device", "cpu", "--log", str(tmp_path / "p.log"), "--quiet",
                                 "--param", "max_iterations=300", "--param", "density_weight=2e-3",
                                 "--param", "dp_rounds=1"])
    assert r.exit_code == 0, r.output + repr(r.exception)
    d = read_design(aux)
    placed = read_placement(out, d)
    ref = read_placement(macros_pl, d, require_all=False)
    m = d.macro_mask
    assert np.array_equal(placed.x[m], ref.x[m]) and np.array_equal(placed.y[m], ref.y[m])
    assert check_legality(d, placed).legal
    assert hpwl(d, placed) < 3.0e6  # DREAMPlace: 2.37e6 with its full schedule


def test_place_fails_clearly_when_cells_do_not_fit(tmp_path):
    from flow.errors import PlacementError

    d = tiny_design(cells=200, macros=1, util=0.6, seed=7)
    d.width[:200] *= 3
    with pytest.raises(PlacementError, match="exceeds"):
        place(d, seed=0, device="cpu", params=FAST, log_path=tmp_path / "f.log")
    assert "FAILED" in (tmp_path / "f.log").read_text()


def test_bench_suite_placer_without_dreamplace_uses_the_stored_reference(monkeypatch, tmp_path):
    """`flow bench --suite placer` on ibm01 with no DREAMPlace install: one fresh `flow place` process,
    its row against the stored reference run (said so), legal, macros untouched, peak memory measured."""
    import json

    from flow.commands.bench import bench

    monkeypatch.setenv("DREAMPLACE_ROOT", str(tmp_path / "none"))
    r = CliRunner().invoke(bench, ["--suite", "placer", "--designs", "ibm01", "--work", str(tmp_path)])
    assert r.exit_code == 0, r.output + repr(r.exception)
    row = json.loads((tmp_path / "bench_placer_fixed.json").read_text())["results"][0]
    assert row["ok"] and row["legal"] and row["macros_untouched"] and row["reference"] == "stored"
    assert row["hpwl_ratio"] < 1.03 and row["peak_mb"] > 50 and row["cpu_s"] > 0
    assert "stored" in r.output and "ibm01" in r.output


def test_place_with_dreamplace_not_installed_is_a_clear_error(monkeypatch, tmp_path):
    from flow.commands.place import place as place_cmd

    monkeypatch.setenv("DREAMPLACE_ROOT", str(tmp_path / "none"))
    out = tmp_path / "x.pl"
    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    r = CliRunner().invoke(place_cmd, [str(aux), "--placer", "dreamplace", "--out", str(out)])
    assert r.exit_code != 0 and "not installed" in str(r.exception)
    assert not out.exists()


def test_bench_suite_placer_takes_a_design_path(monkeypatch, tmp_path):
    """A design with no stored reference, given as a path: placed with its own macros fixed, the row says
    `reference: none` when no DREAMPlace is installed."""
    from flow.bookshelf.writer import write_design
    from flow.generate import generate_design
    from flow.placer.bench import run_placer_bench

    monkeypatch.setenv("DREAMPLACE_ROOT", str(tmp_path / "none"))
    d, ref = generate_design(cells=600, macros=4, pads=16, seed=3, name="pathdesign")
    aux = write_design(d, tmp_path / "design", name="pathdesign", placement=ref)  # its legal macros
    row = run_placer_bench([str(aux)], "fixed", work=tmp_path / "work")[0]
    assert row["design"] == "pathdesign" and row["reference"] == "none"
    assert row["ok"] and row["legal"] and row["macros_untouched"] and row["peak_mb"] > 0
    # the cost curve's call (no stored runs): no benchmarks folder needed for a design given as a path
    from flow.placer.bench import run_one

    monkeypatch.delenv("FLOW_BENCHMARKS", raising=False)
    one = run_one(str(aux), "fixed", placer="builtin", work=tmp_path / "curve", refs={}, threads=1)
    assert one["ok"] and one["legal"] and one["hpwl"] == row["hpwl"]


def test_bench_keeps_a_generated_designs_reference_macros(tmp_path):
    """`flow generate` writes <name>.ref.pl beside the .aux: the placer suite's fixed mode keeps those macros."""
    from flow.placer.bench import generated_reference

    aux = tmp_path / "g.aux"
    aux.write_text("RowBasedPlacement : g.nodes g.nets g.wts g.pl g.scl\n")
    assert generated_reference(str(aux)) is None
    (tmp_path / "g.ref.pl").write_text("UCLA pl 1.0\n")
    assert generated_reference(str(aux)) == tmp_path / "g.ref.pl"
    assert generated_reference("ibm01") is None
