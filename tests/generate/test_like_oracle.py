"""`generate --like` on an original-format ISPD2005 design: `initial` is an oracle there (said by the
generator, ref.json, the run and the table); --shuffle-macros draws the nets around new legal macro
positions so that the design's .pl no longer encodes the answer."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from flow.bookshelf import read_design, read_placement
from flow.cli import cli
from flow.generate import generate_design
from flow.generate.marker import oracle_note
from flow.methods.registry import get_method
from flow.metrics import check_legality, hpwl
from tests.conftest import BENCH, bench_aux
from tests.ispd2005.original import write_original


@pytest.fixture(scope="module")
def orig_aux(tmp_path_factory):
    return write_original(tmp_path_factory.mktemp("orig"), name="orig", cells=900, macros=12, pads=60, seed=2)


def _generate(orig_aux, out, *extra):
    res = CliRunner().invoke(cli, ["generate", "--like", str(orig_aux), "--out", str(out), "--seed", "1", *extra])
    assert res.exit_code == 0, res.output
    return out / "orig_like.aux", res.output, json.loads((out / "orig_like.ref.json").read_text())


def test_like_says_initial_is_an_oracle(orig_aux, tmp_path):
    aux, output, info = _generate(orig_aux, tmp_path)
    assert info["initial_is_oracle"] is True and "`initial` is an oracle" in output
    d, ref = read_design(aux), read_placement(tmp_path / "orig_like.ref.pl", read_design(aux))
    m = d.macro_mask
    assert m.sum() == 12 and np.array_equal(d.placement.x[m], ref.x[m])  # the .pl holds the nets' answer
    res = get_method("initial").sample(d, seed=0, device="cpu", work_dir=tmp_path, options={})
    assert res.info["oracle"] and "oracle" in res.info["warnings"][0]


def test_shuffle_macros_keeps_the_real_positions_out_of_the_nets(orig_aux, tmp_path):
    aux, output, info = _generate(orig_aux, tmp_path, "--shuffle-macros")
    assert info["initial_is_oracle"] is False and info["params"]["shuffle_macros"] is True
    assert "oracle" not in output and "fair baseline" in output
    src, d = read_design(orig_aux), read_design(aux)
    ref = read_placement(tmp_path / "orig_like.ref.pl", d)
    m = d.macro_mask
    assert np.array_equal(d.placement.x[m], src.placement.x[m])  # the .pl keeps the real design's macros
    assert (np.abs(ref.x[m] - d.placement.x[m]) + np.abs(ref.y[m] - d.placement.y[m]) > 0).sum() >= 10
    assert oracle_note(aux.parent, "orig_like") is None
    assert "warnings" not in get_method("initial").sample(d, seed=0, device="cpu", work_dir=tmp_path, options={}).info


def test_shuffle_needs_like(tmp_path):
    res = CliRunner().invoke(cli, ["generate", "--out", str(tmp_path), "--shuffle-macros"])
    assert res.exit_code != 0 and "--like" in str(res.exception)


def test_shuffle_on_real_adaptec1_is_legal_and_not_encoded():
    aux = bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")
    d, ref = generate_design(like=aux, nets=20000, pins=80000, seed=2, shuffle_macros=True)
    m = d.macro_mask
    assert d.generator_params["macros_shuffled"] == 63 and not d.generator_params["initial_is_oracle"]
    # legal once the macros may move (MMS form): only the 63 shuffled terminals count as "fixed moved"
    rep = check_legality(d, ref).to_dict()
    assert rep["fixed_moved"] == 63 and {k: v for k, v in rep["violations"].items() if k != "fixed_moved"} == {
        k: 0 for k in rep["violations"] if k != "fixed_moved"}
    real = ref.copy()
    real.x[m], real.y[m] = d.placement.x[m], d.placement.y[m]
    assert hpwl(d, real) > 3 * hpwl(d, ref)  # the nets follow the new positions, not the .pl's


def test_table_of_a_like_design_notes_the_oracle(orig_aux, tmp_path):
    aux, _, _ = _generate(orig_aux, tmp_path / "gen")
    env = {**os.environ, "FLOW_BENCHMARKS": str(BENCH), "OMP_NUM_THREADS": "1",
           "FLOW_PLACER_PARAMS": json.dumps({"max_iterations": 30, "min_iterations": 10, "detailed": False,
                                             "gp_fail_overflow": 1.0})}
    r = subprocess.run([sys.executable, "-m", "flow.cli", "table", "--designs", str(aux), "--methods", "initial",
                        "--seeds", "1", "--placer", "builtin", "--device", "cpu", "--no-plots", "--no-progress",
                        "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "t.csv")],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "converted to its MMS form" in r.stderr and "warning: method initial on orig_like" in r.stderr
    assert "oracle" in (tmp_path / "t.md").read_text()
    assert "oracle" in (tmp_path / "runs" / "orig_like" / "initial" / "seed0" / "run.log").read_text()
