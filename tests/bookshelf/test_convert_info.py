"""`flow convert mms` against the real MMS adaptec1 file, and `flow info` output."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
from click.testing import CliRunner

from flow.bookshelf.reader import read_nodes
from flow.cli import cli
from tests.conftest import bench_aux


def _frame(path):
    names, w, h, term, _ = read_nodes(path)
    return pd.DataFrame({"w": w, "h": h, "terminal": term}, index=names)


def test_convert_mms_matches_real_mms_file(tmp_path):
    aux = bench_aux("ispd2005-partial/adaptec1/adaptec1.aux")
    truth = _frame(bench_aux("mms-partial/adaptec1/adaptec1.nodes"))
    res = CliRunner().invoke(cli, ["convert", "mms", str(aux), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    ours = _frame(tmp_path / "adaptec1.nodes")
    assert set(ours.index) == set(truth.index)
    assert ours.loc[truth.index].equals(truth)
    assert int(ours.terminal.sum()) == 480  # the 63 in-core macros became movable


def test_info_json_keys_and_counts():
    aux = bench_aux("iccad04/ibm01/ibm01.aux")
    res = CliRunner().invoke(cli, ["info", str(aux), "--json"])
    assert res.exit_code == 0, res.output
    info = json.loads(res.output)
    expect = {
        "nodes": 12752,
        "terminals": 246,
        "macros": 246,
        "pads": 246,
        "cells": 12260,
        "nets": 14111,
        "pins": 50566,
        "rows": 144,
    }
    assert {k: info[k] for k in expect} == expect
    assert info["core"] == [0.0, 0.0, 2295.0, 2304.0]
    assert 0 < info["utilization"] < 1


def test_info_by_name(monkeypatch):
    aux = bench_aux("iccad04/ibm02/ibm02.aux")
    monkeypatch.setenv("FLOW_BENCHMARKS", str(aux.parents[2]))
    res = CliRunner().invoke(cli, ["info", "ibm02"])
    assert res.exit_code == 0 and "19601" in res.output
    adaptec = CliRunner().invoke(cli, ["info", "adaptec1", "--allow-missing", "--json"])
    assert json.loads(adaptec.output)["macros"] == 63
    assert np.isclose(json.loads(adaptec.output)["core"][2], 11151.0)
