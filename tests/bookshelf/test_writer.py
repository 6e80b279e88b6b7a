"""Writer: normalized output that strict parsers accept, and an exact round trip."""

from __future__ import annotations

import re

import numpy as np
import pytest

from flow.bookshelf import read_design, write_design, write_pl
from flow.bookshelf.reader import read_pl
from tests.bookshelf.tinyfiles import write_tiny
from tests.conftest import bench_aux

ARRAYS = (
    "node_names",
    "width",
    "height",
    "terminal",
    "terminal_ni",
    "net_names",
    "net_start",
    "pin_node",
    "pin_dx",
    "pin_dy",
    "pin_dir",
    "net_weight",
)


def assert_same(a, b):
    for f in ARRAYS:
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    for f in ("x", "y", "orient"):
        assert np.array_equal(getattr(a.placement, f), getattr(b.placement, f)), f
    assert np.array_equal(a.fixed, b.fixed)  # the writer adds /FIXED to terminals; fixedness is unchanged
    for f in ("y", "height", "site_width", "site_spacing", "x0", "num_sites", "orient"):
        assert np.array_equal(getattr(a.rows, f), getattr(b.rows, f)), f


@pytest.mark.parametrize("rel", ["iccad04/ibm01/ibm01.aux", "ispd02/ibm01/ibm01.aux", None])
def test_round_trip_identical(rel, tmp_path):
    src = read_design(bench_aux(rel) if rel else write_tiny(tmp_path / "src"))
    aux = write_design(src, tmp_path / "out")
    back = read_design(aux)
    assert_same(src, back)
    again = read_design(write_design(back, tmp_path / "again"))
    assert_same(back, again)
    for ext in ("nodes", "nets", "pl", "scl", "wts"):
        assert (tmp_path / "out" / f"{src.name}.{ext}").read_text() == (
            tmp_path / "again" / f"{src.name}.{ext}"
        ).read_text()


def test_output_is_strict_bookshelf(tmp_path):
    """What DREAMPlace's parser needs: net names, `: dx dy` on every pin, no exponents, /FIXED, net .wts."""
    src = read_design(bench_aux("ispd02/ibm01/ibm01.aux"))  # unnamed nets, no offsets, node-weight .wts
    aux = write_design(src, tmp_path)
    nets = (tmp_path / "ibm01.nets").read_text().splitlines()
    heads = [ln for ln in nets if ln.startswith("NetDegree")]
    pins = [ln for ln in nets[4:] if ln and not ln.startswith("NetDegree")]
    assert len(heads) == 14111 and all(len(h.split()) == 4 for h in heads)
    assert len(pins) == 50566 and all(len(p.split()) == 5 and p.split()[2] == ":" for p in pins)
    number = re.compile(r"\d[eE][-+]?\d")
    for ext in ("nodes", "nets", "pl"):
        assert not number.search((tmp_path / f"ibm01.{ext}").read_text()), ext
    pl = (tmp_path / "ibm01.pl").read_text()
    assert pl.count("/FIXED") == 246  # every terminal pad carries /FIXED
    assert (tmp_path / "ibm01.wts").read_text().split() == ["UCLA", "wts", "1.0"]
    assert read_design(aux).num_pins == 50566


def test_exponent_written_as_plain_decimal(tmp_path):
    src = read_design(write_tiny(tmp_path / "src"))
    write_design(src, tmp_path / "out")
    text = (tmp_path / "out" / "tiny.nets").read_text()
    assert "0.00000000000000177636" in text and "e-15" not in text


def test_write_pl_with_fixed_override(tmp_path):
    d = read_design(write_tiny(tmp_path / "src"))
    fixed = d.macro_mask | d.fixed
    write_pl(tmp_path / "f.pl", d, fixed=fixed)
    names, x, y, orient, flag = read_pl(tmp_path / "f.pl")
    assert flag.tolist() == fixed.tolist()
    assert "p2\t100\t40\t:\tN /FIXED_NI" in (tmp_path / "f.pl").read_text()
