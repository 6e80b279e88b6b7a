"""An original-format ISPD2005 design is placed in its MMS form: detection, the paper's counts, the real
MMS files winning (--mms-dir), the cache, and `flow run` end to end (with --as-given as the way out)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from flow.bookshelf import read_design
from flow.bookshelf.writer import nodes_text
from flow.ispd2005.detect import original_ispd2005, read_geometry
from flow.ispd2005.mms import count_mismatch, rule_macros, to_mms
from flow.ispd2005.select import placed_form
from tests.conftest import BENCH, bench_aux
from tests.ispd2005.original import write_original

FAST = {"max_iterations": 30, "min_iterations": 10, "detailed": False, "gp_fail_overflow": 1.0}


@pytest.fixture(scope="module")
def orig_aux(tmp_path_factory) -> Path:
    return write_original(tmp_path_factory.mktemp("orig"))


def test_detects_original_format_only(orig_aux, tmp_path):
    why = original_ispd2005(read_geometry(orig_aux))
    assert why and "63 terminals" in why and "480 others" in why
    mms = placed_form(orig_aux, tmp_path / "runs").aux
    assert original_ispd2005(read_geometry(mms)) is None  # its macros are movable
    assert original_ispd2005(read_geometry(bench_aux("iccad04/ibm01/ibm01.aux"))) is None
    real = original_ispd2005(read_geometry(bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")))
    assert real and "63 terminals" in real and "480 others" in real


def test_counts_against_the_paper():
    assert count_mismatch("adaptec1", 63, 480) is None
    assert count_mismatch("not-in-the-paper", 1, 2) is None
    d = read_design(bench_aux("ispd2005-partial/adaptec2/adaptec2.aux"), allow_missing=True)
    macros = int(rule_macros(d).sum())
    warn = count_mismatch("adaptec2", macros, int(d.terminal.sum()) - macros)
    assert macros == 159 and "159" in warn and "407" in warn and "127 macros" in warn and "439 pads" in warn


def test_converted_once_then_cached_and_redone_when_the_source_changes(orig_aux, tmp_path):
    src = tmp_path / "src"
    shutil.copytree(orig_aux.parent, src)
    aux = src / orig_aux.name
    first = placed_form(aux, tmp_path / "runs")
    assert first.form == "mms-converted" and "63 movable macros, 480 fixed pads" in first.lines[0]
    assert first.aux == tmp_path / "runs" / "_mms" / "adaptec1" / "adaptec1.aux" and not first.warnings
    mms = read_design(first.aux)
    assert int((mms.macro_mask & mms.movable).sum()) == 63 and int(mms.terminal.sum()) == 480
    assert (mms.width[mms.terminal] == 0).all()
    again = placed_form(aux, tmp_path / "runs")
    assert again.form == "mms-cached" and "converted before" in again.lines[0]
    pl = src / "adaptec1.pl"
    pl.write_text(pl.read_text() + "\n")  # same placement, other bytes: the source changed
    assert placed_form(aux, tmp_path / "runs").form == "mms-converted"
    assert not list((tmp_path / "runs" / "_mms").glob(".*"))  # no temp or old folder left
    assert placed_form(aux, tmp_path / "runs", as_given=True).aux == aux


def test_real_mms_files_win(orig_aux, tmp_path):
    d = read_design(orig_aux)
    macro = rule_macros(d)
    kept = macro.nonzero()[0][:3]  # the "paper" keeps three of them as pads
    macro[kept] = False
    only_nodes = tmp_path / "mms-nodes"
    only_nodes.mkdir()
    (only_nodes / "adaptec1.nodes").write_text(nodes_text(to_mms(d, macro)))
    c = placed_form(orig_aux, tmp_path / "runs", mms_dir=only_nodes)
    assert c.form == "mms-converted" and "--mms-dir" in c.lines[0] and "60 movable macros" in c.lines[0]
    assert int((read_design(c.aux).macro_mask & read_design(c.aux).movable).sum()) == 60
    full = tmp_path / "mms-full" / "adaptec1"
    shutil.copytree(c.aux.parent, full)
    c2 = placed_form(orig_aux, tmp_path / "runs2", mms_dir=full.parent)
    assert c2.form == "mms-dir" and c2.aux == full / "adaptec1.aux" and "real MMS files" in c2.lines[0]


def _flow(*args, cwd):
    env = {**os.environ, "FLOW_BENCHMARKS": str(BENCH), "OMP_NUM_THREADS": "1", "FLOW_PLACER_PARAMS": json.dumps(FAST)}
    return subprocess.run([sys.executable, "-m", "flow.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def test_flow_run_places_the_mms_form(orig_aux, tmp_path):
    common = ("--seeds", "1", "--placer", "builtin", "--device", "cpu", "--no-plots", "--out", str(tmp_path / "runs"))
    r = _flow("run", str(orig_aux), "--method", "initial", *common, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "original-format ISPD2005" in r.stderr and "converted to its MMS form" in r.stderr
    met = json.loads((tmp_path / "runs" / "adaptec1" / "initial" / "seed0" / "metrics.json").read_text())
    assert met["status"] == "ok" and met["legal"] is True and met["method_info"]["macros"] == 63
    # the as-given design: a MaskPlace file (centres) of its 63 fixed macros places nothing: the seed fails
    d = read_design(orig_aux)
    m = d.macro_mask.nonzero()[0]
    cx, cy = d.placement.x + d.width / 2 + 24, d.placement.y + d.height / 2
    f = tmp_path / "macros.pl"
    f.write_text("".join(f"{d.node_names[i]} {cx[i]:g} {cy[i]:g}\n" for i in m))
    bad = _flow("run", str(orig_aux), "--method", f"pl:{f}", "--as-given", *common, cwd=tmp_path)
    assert bad.returncode != 0 and "placed no macro" in bad.stdout + bad.stderr
    assert "63 macros are fixed" in bad.stdout + bad.stderr and "converted to its MMS form" not in bad.stderr
    assert json.loads((tmp_path / "runs" / "adaptec1" / "pl-macros" / "seed0" / "metrics.json").read_text())[
        "status"] == "failed"


def test_a_partial_original_is_a_clear_error(tmp_path):
    from flow.errors import FlowError

    aux = bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")
    with pytest.raises(FlowError, match=r"original-format ISPD2005 .* its MMS form cannot be made: .*\.nets"):
        placed_form(aux, tmp_path / "runs")
    assert not list((tmp_path / "runs" / "_mms").glob("*")) and not list((tmp_path / "runs" / "_mms").glob(".*"))
