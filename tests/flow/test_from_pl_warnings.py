"""pl:PATH: what the file gives but the method does not take is a warning; placing no macro is an error."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from flow.errors import FlowError
from flow.methods.registry import get_method


def _sample(design, path, tmp_path, **options):
    return get_method(f"pl:{path}").sample(design, seed=0, device="cpu", work_dir=tmp_path, options=options)


def _lines(design, idx, dx=0.0):
    p = design.placement
    return "".join(f"{design.node_names[i]} {p.x[i] + dx:g} {p.y[i]:g} : N\n" for i in idx)


def test_missed_macros_pads_and_cells_are_warnings(gen_design, tmp_path):
    d = gen_design
    m = np.flatnonzero(d.macro_mask & d.movable)
    pads = np.flatnonzero(d.pad_mask)[:4]
    cell = np.flatnonzero(d.cell_mask)[:2]
    f = tmp_path / "part.pl"
    f.write_text("UCLA pl 1.0\n" + _lines(d, m[2:], 12) + _lines(d, pads, 7) + _lines(d, cell, 5))
    res = _sample(d, f, tmp_path)
    w = res.info["warnings"]
    assert res.info["macros_placed"] == len(m) - 2
    assert any(s.startswith("2 movable macros are not in") and str(d.node_names[m[0]]) in s for s in w)
    assert any(s.startswith("4 pads") and "--pads as-given" in s for s in w)
    assert any(s.startswith("2 std-cell lines") for s in w)
    clean = tmp_path / "all.pl"
    clean.write_text("UCLA pl 1.0\n" + _lines(d, m, 12))
    assert "warnings" not in _sample(d, clean, tmp_path).info


def test_fixed_macros_ignored_is_a_warning(gen_design, tmp_path):
    d = gen_design
    m = np.flatnonzero(d.macro_mask & d.movable)
    terminal = d.terminal.copy()
    terminal[m[0]] = True  # one macro is a fixed terminal in this design
    d1 = replace(d, terminal=terminal, _kind=None)
    f = tmp_path / "moved.pl"
    f.write_text("UCLA pl 1.0\n" + _lines(d1, m, 12))
    res = _sample(d1, f, tmp_path)
    assert res.info["fixed_macros_ignored"] == 1 and res.info["macros_placed"] == len(m) - 1
    assert any(s.startswith("1 macros in") and "fixed" in s for s in res.info["warnings"])
    assert res.placement.x[m[0]] == d.placement.x[m[0]]


def test_placing_no_macro_is_an_error(gen_design, tmp_path):
    d = gen_design
    f = tmp_path / "cells.pl"
    f.write_text("UCLA pl 1.0\n" + _lines(d, np.flatnonzero(d.cell_mask)[:3], 5))
    with pytest.raises(FlowError, match=r"placed no macro of 'tiny' \(8 movable macros"):
        _sample(d, f, tmp_path)
