"""The method registry and the sanity baselines."""

from __future__ import annotations

import numpy as np
import pytest

from flow.errors import FlowError
from flow.methods import get_method, list_methods, register
from flow.methods.registry import BUILTIN, _load, method_slug


def test_list_and_unknown():
    names = [n for n, _ in list_methods()]
    for n in ("initial", "random", "dreamplace-mixed", "macrodiff", "pl:PATH"):
        assert n in names
    assert all(desc for _, desc in list_methods())
    with pytest.raises(FlowError, match="unknown method 'nope'"):
        get_method("nope")
    assert BUILTIN["macrodiff"][0] == "macrodiff.method:MacroDiffMethod"
    assert method_slug("pl:some/dir/res.pl") == "pl-res"


def test_failed_import_is_a_flow_error():
    with pytest.raises(FlowError, match="cannot import"):
        _load("flow_no_such_module.method:X", "ghost")


def test_register_plugin(gen_design, tmp_path):
    class Shift:
        name = "shift"

        def sample(self, design, *, seed, device, work_dir, options):
            from flow.methods.base import MethodResult

            p = design.placement.copy()
            p.x[design.macro_mask] += 1
            return MethodResult(p, {}, {})

    register("shift", Shift, "test plug-in")
    assert ("shift", "test plug-in") in list_methods()
    assert get_method("shift").name == "shift"
    with pytest.raises(FlowError):
        register("pl:x", Shift)


def test_initial_and_random(gen_design, tmp_path):
    d = gen_design
    m = d.macro_mask & d.movable
    init = get_method("initial").sample(d, seed=0, device="cpu", work_dir=tmp_path, options={})
    assert np.array_equal(init.placement.x, d.placement.x)
    rnd = get_method("random")
    a = rnd.sample(d, seed=5, device="cpu", work_dir=tmp_path, options={}).placement
    b = rnd.sample(d, seed=5, device="cpu", work_dir=tmp_path, options={}).placement
    c = rnd.sample(d, seed=6, device="cpu", work_dir=tmp_path, options={}).placement
    assert np.array_equal(a.x, b.x) and not np.array_equal(a.x[m], c.x[m])
    xl, yl, xh, yh = d.core
    assert (a.x[m] >= xl).all() and (a.x[m] + d.width[m] <= xh).all()
    assert (a.y[m] >= yl).all() and (a.y[m] + d.height[m] <= yh).all()
    other = ~m
    assert np.array_equal(a.x[other], d.placement.x[other]) and np.array_equal(a.y[other], d.placement.y[other])
