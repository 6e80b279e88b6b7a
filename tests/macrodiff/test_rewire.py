"""Configuration-model rewiring keeps every macro and net degree (and each macro's own pins)."""

from __future__ import annotations

import numpy as np
import pytest

from flow.design import MACRO
from macrodiff.rewire import macro_degrees, macro_pins, rewire
from tests.conftest import bench_aux


def _check(d, seed):
    r = rewire(d, seed=seed)
    a_node, a_net = macro_degrees(d)
    b_node, b_net = macro_degrees(r)
    assert np.array_equal(a_node, b_node)
    assert np.array_equal(a_net, b_net)
    n = d.num_nodes
    assert np.array_equal(np.bincount(d.pin_node, minlength=n), np.bincount(r.pin_node, minlength=n))
    assert np.array_equal(d.net_start, r.net_start)
    mp = macro_pins(d)
    assert (r.kind[r.pin_node[mp]] == MACRO).all()
    assert not np.array_equal(d.pin_node[mp], r.pin_node[mp])  # something moved

    def pins_of(design):  # each macro's multiset of pin offsets is unchanged
        k = macro_pins(design)
        return sorted(zip(design.pin_node[k], np.round(design.pin_dx[k], 6), np.round(design.pin_dy[k], 6),
                          strict=True))

    assert pins_of(d) == pins_of(r)
    other = np.setdiff1d(np.arange(d.num_pins), mp)
    assert np.array_equal(d.pin_node[other], r.pin_node[other])


def test_rewire_generated(small_design):
    _check(small_design, 0)
    _check(small_design, 1)


def test_rewire_ibm01():
    from flow.bookshelf import read_design

    _check(read_design(bench_aux("iccad04/ibm01/ibm01.aux")), 5)


def test_rewire_is_seeded(small_design):
    a, b = rewire(small_design, seed=3), rewire(small_design, seed=3)
    assert np.array_equal(a.pin_node, b.pin_node)
    if macro_pins(small_design).size < 4:
        pytest.skip("too few macro pins")
    assert not np.array_equal(a.pin_node, rewire(small_design, seed=4).pin_node)
