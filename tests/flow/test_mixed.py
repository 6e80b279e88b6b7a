"""`dreamplace-mixed` (one mixed-size run is the final placement) and `mixed-macros` (its macros, cells
placed again), with the built-in placer; a mixed-size result DREAMPlace calls illegal, with the stand-in:
repaired in finalize and marked, or failing the seed with DREAMPlace's log line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flow.bookshelf import read_design, read_placement, write_design
from flow.metrics import check_legality
from flow.stages.runner import RunConfig, resolve, run_seed

STANDIN = Path(__file__).resolve().parents[1] / "dreamplace_standin"
FAST = {"max_iterations": 40, "min_iterations": 10, "dp_rounds": 1, "gp_fail_overflow": 1.0}


def _cfg(tmp_path, method, placer="builtin", params=None):
    return resolve(RunConfig(method=method, placer=placer, device="cpu", out=tmp_path / "runs", plots=False,
                             placer_params=dict(FAST if params is None else params), timeout=60))


def _json(folder, name):
    return json.loads((folder / name).read_text())


def test_dreamplace_mixed_is_one_run_that_the_flow_does_not_place_again(gen_design, tmp_path):
    d = gen_design
    r = run_seed(d, _cfg(tmp_path, "dreamplace-mixed"), 0)
    assert r.status == "ok", r.reason
    f = r.folder
    sample, final = read_placement(f / "01-sample.pl", d), read_placement(f / "04-final.pl", d)
    cells = d.cell_mask & d.movable
    assert not np.array_equal(sample.x[cells], d.placement.x[cells])  # the cells were placed by the method
    for name in ("02-legalize.pl", "03-place.pl", "04-final.pl"):  # ... and nothing moved them afterwards
        p = read_placement(f / name, d)
        assert np.array_equal(p.x, sample.x) and np.array_equal(p.y, sample.y), name
    for name, key in (("02-legalize.json", "legalizer"), ("03-place.json", "placer")):
        js = _json(f, name)
        assert js["passed_through"] is True and js[key] is None and js["report"]["placed_by"] == "sample"
    m = _json(f, "metrics.json")
    assert m["legal"] is True and m["placed_by"] == "sample" and m["repaired_in_finalize"] is False
    assert m["hpwl"] == pytest.approx(m["method_info"]["placer_hpwl"])  # scored as the placer returned it
    assert np.array_equal(final.x, sample.x)
    again = run_seed(d, _cfg(tmp_path, "dreamplace-mixed"), 0)
    assert again.ran == [] and len(again.skipped) == 5


def test_mixed_macros_keeps_the_macros_and_places_the_cells_again(gen_design, tmp_path):
    d = gen_design
    r = run_seed(d, _cfg(tmp_path, "mixed-macros", params={**FAST, "detailed": False}), 0)
    assert r.status == "ok", r.reason
    f = r.folder
    sample, placed = read_placement(f / "01-sample.pl", d), read_placement(f / "03-place.pl", d)
    cells, macros = d.cell_mask & d.movable, d.macro_mask & d.movable
    assert np.array_equal(sample.x[cells], d.placement.x[cells])  # only macros from the method
    assert not np.array_equal(placed.x[cells], sample.x[cells])
    legalized = read_placement(f / "02-legalize.pl", d)
    assert np.array_equal(placed.x[macros], legalized.x[macros])
    assert _json(f, "03-place.json")["placer"] == "builtin"
    assert _json(f, "metrics.json")["placed_by"] == "place"


@pytest.fixture
def legal_aux(gen_design, ref_pl, tmp_path):
    """The generated design written with its legal reference as its own .pl (macros not overlapping)."""
    ref = read_placement(ref_pl, gen_design)
    return write_design(gen_design.with_placement(ref), tmp_path / "legal", name="legal", placement=ref)


def test_an_illegal_dreamplace_mixed_result_is_repaired_and_marked(legal_aux, tmp_path, monkeypatch, capsys):
    from flow.tables import build_table

    monkeypatch.setenv("DREAMPLACE_ROOT", str(STANDIN))
    monkeypatch.setenv("DREAMPLACE_STANDIN_MODE", "ism_overlap")  # a cell left on a macro, as ibm06
    d = read_design(legal_aux)
    cfg = _cfg(tmp_path, "dreamplace-mixed", placer="dreamplace", params={})
    r = run_seed(d, cfg, 0)
    assert r.status == "ok", r.reason
    m = _json(r.folder, "metrics.json")
    assert m["legal"] is True and m["repaired_in_finalize"] is True
    assert m["violations_before_repair"] == {"cell_macro_overlaps": 1}
    assert "Independent set matching legal flag = 0" in m["dreamplace_illegal"][0]
    rep = m["repair"]
    assert rep["cells_moved"] >= 1 and rep["macros_moved"] == 0 and rep["displacement_max"] > 0
    assert check_legality(d, read_placement(r.folder / "04-final.pl", d)).legal
    err = capsys.readouterr().err
    assert "sample: DREAMPlace reported its mixed-size result illegal" in err
    assert "finalize: illegal placement ({'cell_macro_overlaps': 1}) repaired" in err
    assert "repaired" in (r.folder / "run.log").read_text()
    summary, _, _, paths = build_table([str(legal_aux)], ["dreamplace-mixed"], cfg, tmp_path / "t.csv",
                                       progress=False)
    assert summary.iloc[0]["repaired"] == 1 and summary.iloc[0]["repair_cells_moved"] == rep["cells_moved"]
    md = paths["md"].read_text()
    assert " †" in md and "legal dreamplace-mixed: 1 of 1 seeds" in md
    assert r"$^\dagger$" in paths["tex"].read_text()


def test_overlapping_macros_in_a_mixed_result_are_legalized_and_marked(gen_design, tmp_path, monkeypatch, capsys):
    """A mixed-size method's macros are the placer's own: overlapping ones are legalized in finalize by the
    flow's macro legalizer, then the cells; metrics.json and the run's output say what moved."""
    monkeypatch.setenv("DREAMPLACE_ROOT", str(STANDIN))  # the stand-in keeps the .pl's overlapping macros
    monkeypatch.delenv("DREAMPLACE_STANDIN_MODE", raising=False)
    r = run_seed(gen_design, _cfg(tmp_path, "dreamplace-mixed", placer="dreamplace", params={}), 0)
    assert r.status == "ok", r
    m = _json(r.folder, "metrics.json")
    assert m["legal"] is True and m["repaired_in_finalize"] is True
    assert m["violations_before_repair"].get("macro_macro_overlaps", 0) >= 1
    rep = m["repair"]
    assert rep["macros_moved"] >= 1 and rep["macro_displacement_max"] > 0 and "macro legalizer" in rep["method"]
    d = gen_design
    assert check_legality(d, read_placement(r.folder / "04-final.pl", d)).legal
    err = capsys.readouterr().err
    assert "DREAMPlace reported its mixed-size result illegal" in err
    assert f"{rep['macros_moved']} macros moved" in err
