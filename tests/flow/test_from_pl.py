"""pl:PATH import: format detection, centre conversion, pad rule, missed macros, unknown names."""

from __future__ import annotations

import numpy as np
import pytest

from flow.errors import FlowError
from flow.methods.from_pl import import_pl
from flow.methods.registry import get_method


def _macros(design):
    return np.flatnonzero(design.macro_mask & design.movable)


def _write(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def _target(design, seed=0):
    """Distinct macro lower-left positions on the row grid (not the design's own)."""
    m = _macros(design)
    xl, yl, xh, yh = design.core
    rh = design.rows.row_height
    rng = np.random.default_rng(seed)
    x = np.round(xl + rng.random(len(m)) * (xh - xl - design.width[m]))
    y = yl + rh * np.floor(rng.random(len(m)) * ((yh - yl - design.height[m]) // rh))
    return m, x, y


def test_bookshelf_lower_left_with_header(gen_design, tmp_path):
    d = gen_design
    m, x, y = _target(d)
    names = d.node_names
    lines = ["UCLA pl 1.0", ""] + [f"{names[i]} {x[k]:g} {y[k]:g} : N" for k, i in enumerate(m)]
    p, info = import_pl(_write(tmp_path / "a.pl", lines), d)
    assert info["format"].startswith("bookshelf") and "header" in info["format_reason"]
    assert np.array_equal(p.x[m], x) and np.array_equal(p.y[m], y)
    assert info["macros_placed"] == len(m) and info["macros_missed"] == 0


def test_maskplace_centres_bare_lines(gen_design, tmp_path):
    d = gen_design
    m, x, y = _target(d, 1)
    cx, cy = x + d.width[m] / 2 + 0.25, y + d.height[m] / 2 + 0.25  # off the row grid as centres usually are
    lines = [f"{d.node_names[i]} {cx[k]} {cy[k]}" for k, i in enumerate(m)]
    p, info = import_pl(_write(tmp_path / "mp.pl", lines), d)
    assert info["coords"] == "centre" and "MaskPlace" in info["format_reason"]
    assert np.allclose(p.x[m], x + 0.25) and np.allclose(p.y[m], y + 0.25)
    forced, finfo = import_pl(tmp_path / "mp.pl", d, coords="lower-left")
    assert finfo["coords"] == "lower-left" and "forced" in finfo["format_reason"]
    assert np.allclose(forced.x[m], cx)


def test_bare_lower_left_on_rows_detected(gen_design, tmp_path):
    d = gen_design
    m, x, y = _target(d, 2)
    odd = d.height[m] % (2 * d.rows.row_height) != 0  # centre reading would land off the rows
    assert odd.any()
    lines = [f"{d.node_names[i]} {x[k]:g} {y[k]:g}" for k, i in enumerate(m)]
    p, info = import_pl(_write(tmp_path / "ll.pl", lines), d)
    assert info["coords"] == "lower-left" and np.array_equal(p.y[m], y)
    p2, info2 = import_pl(tmp_path / "ll.pl", d, coords="centre")
    assert info2["coords"] == "centre" and np.allclose(p2.y[m], y - d.height[m] / 2)


def test_pads_fixed_vs_as_given_and_missed(gen_design, tmp_path):
    d = gen_design
    m, x, y = _target(d, 3)
    pads = np.flatnonzero(d.pad_mask)[:5]
    keep = m[1:]  # the first macro is missing from the file
    lines = [f"{d.node_names[i]} {x[k + 1]:g} {y[k + 1]:g} : N" for k, i in enumerate(keep)]
    lines += [f"{d.node_names[i]} 0 0 : N" for i in pads]  # the file tries to move 5 pads to the origin
    lines += [f"{d.node_names[np.flatnonzero(d.cell_mask)[0]]} 5 5 : N"]
    f = _write(tmp_path / "pads.pl", lines)
    p, info = import_pl(f, d)
    assert info["pads_rule"] == "fixed" and info["pads_listed"] == 5 and info["pads_applied"] == 0
    assert info["pads_moved_by_file"] == int(((d.placement.x[pads] != 0) | (d.placement.y[pads] != 0)).sum())
    assert np.array_equal(p.x[d.pad_mask], d.placement.x[d.pad_mask])
    assert info["macros_missed"] == 1 and info["macros_missed_names"] == [str(d.node_names[m[0]])]
    assert p.x[m[0]] == d.placement.x[m[0]] and info["cells_ignored"] == 1
    c = np.flatnonzero(d.cell_mask)[0]
    assert p.x[c] == d.placement.x[c]  # cells come from the design, never from the file
    p2, info2 = import_pl(f, d, pads="as-given")
    assert info2["pads_applied"] == 5 and np.all(p2.x[pads] == 0)


def test_unknown_names_and_bad_options(gen_design, tmp_path):
    d = gen_design
    f = _write(tmp_path / "bad.pl", ["nosuch1 1 2", "nosuch2 3 4", f"{d.node_names[0]} 1 1"])
    with pytest.raises(FlowError, match="nosuch1, nosuch2"):
        import_pl(f, d)
    with pytest.raises(FlowError, match="--pads"):
        import_pl(f, d, pads="sometimes")
    with pytest.raises(FlowError, match="not found"):
        get_method(f"pl:{tmp_path / 'absent.pl'}").sample(d, seed=0, device="cpu", work_dir=tmp_path, options={})


def test_method_through_registry(gen_design, ref_pl, tmp_path):
    meth = get_method(f"pl:{ref_pl}")
    res = meth.sample(gen_design, seed=0, device="cpu", work_dir=tmp_path, options={"coords": None})
    assert res.info["format"].startswith("bookshelf") and res.info["macros_missed"] == 0
    assert meth.input_files == [ref_pl]
