"""Reader: every file variant found in ../shared/benchmarks, and the tiny hand-written design."""

from __future__ import annotations

import gzip
import shutil

import numpy as np
import pytest

from flow.bookshelf import read_design
from flow.bookshelf.reader import read_nodes
from flow.design import CELL, MACRO, ORIENT_CODE, PAD
from tests.bookshelf.tinyfiles import write_tiny
from tests.conftest import bench_aux

ICCAD04 = {  # nodes, terminals, nets, pins, macros (benchmarks README)
    "ibm01": (12752, 246, 14111, 50566, 246),
    "ibm02": (19601, 259, 19584, 81199, 271),
    "ibm03": (23136, 283, 27401, 93573, 290),
    "ibm04": (27507, 287, 31970, 105859, 295),
    "ibm06": (32498, 166, 34826, 128182, 178),
}


def test_tiny_every_variant(tmp_path):
    d = read_design(write_tiny(tmp_path))
    assert list(d.node_names) == ["a", "b", "m1", "m2", "p1", "p2"]
    assert d.width.tolist() == [4, 2, 20, 16, 0, 2]
    assert d.terminal.tolist() == [False] * 4 + [True, True]
    assert d.terminal_ni.tolist() == [False] * 5 + [True]
    assert d.net_degree.tolist() == [3, 2, 2]
    assert list(d.net_names) == ["n0", "n1", "n2"]  # the unnamed net gets a generated name
    assert d.pin_dx.tolist() == [1.5, -0.1, 5, 0, 0, -3, 0]
    assert d.pin_dy.tolist() == [-2, 0, 1.77636e-15, 0, 0, 4, 0]
    assert d.pin_dir.tolist() == [0, 1, 2, 1, 0, 2, 0]
    assert d.net_weight.tolist() == [2, 1, 0.5]
    p = d.placement
    assert p.orient.tolist() == [ORIENT_CODE[o] for o in ("N", "FS", "E", "N", "N", "N")]
    assert p.fixed_flag.tolist() == [False, False, False, True, False, True]
    assert d.fixed.tolist() == [False, False, False, True, True, True]
    assert d.kind.tolist() == [CELL, CELL, MACRO, MACRO, PAD, PAD]
    assert d.core == (0.0, 0.0, 120.0, 48.0)
    assert d.rows.orient.tolist() == [0, ORIENT_CODE["FS"], 0, ORIENT_CODE["FS"]]


def test_gzip_files(tmp_path):
    aux = write_tiny(tmp_path / "plain")
    gz = tmp_path / "gz"
    gz.mkdir()
    for f in (tmp_path / "plain").iterdir():
        if f.suffix == ".aux":
            shutil.copy(f, gz / f.name)
        else:
            (gz / (f.name + ".gz")).write_bytes(gzip.compress(f.read_bytes()))
    a, b = read_design(aux), read_design(gz / "tiny.aux")
    assert np.array_equal(a.pin_dx, b.pin_dx) and np.array_equal(a.placement.x, b.placement.x)


@pytest.mark.parametrize("name", sorted(ICCAD04))
def test_iccad04_counts(name):
    d = read_design(bench_aux(f"iccad04/{name}/{name}.aux"))
    nodes, terms, nets, pins, macros = ICCAD04[name]
    assert (d.num_nodes, int(d.terminal.sum()), d.num_nets, d.num_pins) == (nodes, terms, nets, pins)
    assert int(d.macro_mask.sum()) == macros
    assert int(d.pad_mask.sum()) == terms
    assert (d.macro_mask & d.movable).sum() == macros  # ICCAD04 macros are movable
    assert d.node_weight is not None  # ICCAD04 .wts lists node weights, not net weights
    assert (d.net_weight == 1).all()
    assert ORIENT_CODE["FS"] in set(d.placement.orient[d.pad_mask].tolist())  # pads carry orientations


def test_iccad04_exponent_offsets():
    d = read_design(bench_aux("iccad04/ibm01/ibm01.aux"))
    assert np.isclose(d.pin_dy, 1.77636e-15).any()


def test_ispd02_unnamed_nets_no_offsets_node_weights():
    d = read_design(bench_aux("ispd02/ibm01/ibm01.aux"))
    ref = read_design(bench_aux("iccad04/ibm01/ibm01.aux"))
    assert d.num_nets == 14111 and d.num_pins == 50566
    assert (d.pin_dx == 0).all() and (d.pin_dy == 0).all()
    assert d.net_names[0] == "n0" and len(set(d.net_names)) == d.num_nets
    assert d.node_weight is not None
    assert np.array_equal(d.pin_node, ref.pin_node)  # the same netlist as ICCAD04 ibm01


@pytest.mark.parametrize(
    "rel, nodes, terms",
    [
        ("ispd2005-partial/adaptec1/adaptec1.aux", 211447, 543),
        ("ispd2005-partial/adaptec2/adaptec2.aux", 255023, 566),
        ("ispd2005-partial/bigblue1/bigblue1.aux", 278164, 560),
    ],
)
def test_ispd2005_partial(rel, nodes, terms):
    d = read_design(bench_aux(rel), allow_missing=True)
    assert d.num_nodes == nodes and int(d.terminal.sum()) == terms
    assert d.num_nets == 0
    if "bigblue1" not in rel:  # bigblue1 has no .pl: positions unknown, kinds not meaningful
        assert (d.placement.fixed_flag == d.terminal).all()  # /FIXED on every terminal
        if "adaptec1" in rel:
            assert int(d.macro_mask.sum()) == 63 and int(d.pad_mask.sum()) == 480


def test_mms_stray_last_line(caplog):
    names, w, h, term, _ = read_nodes(bench_aux("mms-partial/adaptec1/adaptec1.nodes"))
    assert len(names) == 211447 and int(term.sum()) == 480
    assert "has no size" in caplog.text
    assert (w[term] == 0).all() and (h[term] == 0).all()
