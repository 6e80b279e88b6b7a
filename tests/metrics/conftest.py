"""Builders of small hand-made designs and of large synthetic row-legal placements."""

from __future__ import annotations

import numpy as np
import pytest

from flow.design import ORIENT_CODE, Design, Placement, Rows


def build_design(nodes, nets, *, rows=4, row_h=10.0, sites=100, site_w=1.0, x0=0.0, name="tiny") -> Design:
    """nodes: (name, w, h, x, y[, orient[, terminal]]); nets: [(weight, [(node, dx, dy), ...]), ...]."""
    names = np.array([n[0] for n in nodes], dtype=object)
    idx = {n: i for i, n in enumerate(names)}
    width = np.array([n[1] for n in nodes], float)
    height = np.array([n[2] for n in nodes], float)
    x = np.array([n[3] for n in nodes], float)
    y = np.array([n[4] for n in nodes], float)
    orient = np.array([ORIENT_CODE[n[5]] if len(n) > 5 else 0 for n in nodes], np.int8)
    term = np.array([bool(n[6]) if len(n) > 6 else False for n in nodes])
    deg = [len(p) for _, p in nets]
    pins = [pin for _, p in nets for pin in p]
    r = Rows(
        y=np.arange(rows) * row_h,
        height=np.full(rows, row_h),
        site_width=np.full(rows, site_w),
        site_spacing=np.full(rows, site_w),
        x0=np.full(rows, x0),
        num_sites=np.full(rows, sites, np.int64),
        orient=np.zeros(rows, np.int8),
        symmetry=np.array(["Y"] * rows, dtype=object),
    )
    return Design(
        name=name,
        node_names=names,
        width=width,
        height=height,
        terminal=term,
        terminal_ni=np.zeros(len(names), bool),
        net_names=np.array([f"n{i}" for i in range(len(nets))], dtype=object),
        net_start=np.concatenate([[0], np.cumsum(deg)]).astype(np.int64),
        pin_node=np.array([idx[p[0]] for p in pins], np.int64),
        pin_dx=np.array([p[1] for p in pins], float),
        pin_dy=np.array([p[2] for p in pins], float),
        pin_dir=np.zeros(len(pins), np.int8),
        net_weight=np.array([wt for wt, _ in nets], float),
        rows=r,
        placement=Placement(x, y, orient, np.zeros(len(names), bool)),
    )


def synthetic_design(cells: int, macros: int = 20, seed: int = 0) -> Design:
    """A row-legal mixed-size placement: columns of stacked macros on the left, cells packed in rows beside."""
    rng = np.random.default_rng(seed)
    row_h = 12.0
    cw = rng.integers(2, 9, cells).astype(float)
    mw = rng.integers(40, 120, macros).astype(float)
    mh = row_h * rng.integers(4, 10, macros)
    # macros: columns of stacked macros left of the cell area, each column as tall as the cell rows
    n_rows = int(np.ceil(np.sqrt(cw.sum() * 1.6 / row_h))) + 2
    col_h = max(n_rows * row_h, float(mh.max()))
    top = np.cumsum(mh)
    col = np.zeros(macros, np.int64)
    base = 0.0
    for i in range(macros):  # macros are few
        if top[i] - base > col_h:
            base = top[i - 1]
            col[i:] += 1
    my = np.concatenate([[0.0], top[:-1]])
    my = my - np.array([my[col == c].min() for c in col])
    col_w = float(mw.max())
    strip = col_w * (col.max() + 1)
    n_rows = max(n_rows, int(np.ceil(col_h / row_h)))
    row_len = float(np.ceil(cw.sum() * 1.6 / n_rows))
    width = strip + row_len
    # cells: fill rows left to right with a one-site gap
    pitch = cw + 1
    cum = np.cumsum(pitch)
    row = np.floor((cum - 1e-9) / (row_len - 10)).astype(np.int64)
    start = np.concatenate([[0], np.flatnonzero(np.diff(row)) + 1])
    offset = cum - pitch - np.repeat((cum - pitch)[start], np.diff(np.append(start, cells)))
    cx, cy = strip + offset, row * row_h
    assert row.max() < n_rows
    mx = col * col_w
    nodes_w = np.concatenate([cw, mw, [1.0, 1.0]])
    nodes_h = np.concatenate([np.full(cells, row_h), mh, [1.0, 1.0]])
    x = np.concatenate([cx, mx, [-5.0, width + 4]])
    y = np.concatenate([cy, my, [0.0, 0.0]])
    n = cells + macros + 2
    names = np.array([f"c{i}" for i in range(cells)] + [f"m{i}" for i in range(macros)] + ["p0", "p1"], dtype=object)
    term = np.zeros(n, bool)
    term[-2:] = True
    deg = rng.choice([2, 3, 4], size=cells, p=[0.6, 0.3, 0.1])
    pin_node = rng.integers(0, n, deg.sum())
    rows = Rows(
        y=np.arange(n_rows) * row_h, height=np.full(n_rows, row_h), site_width=np.ones(n_rows),
        site_spacing=np.ones(n_rows), x0=np.zeros(n_rows), num_sites=np.full(n_rows, int(width), np.int64),
        orient=np.zeros(n_rows, np.int8), symmetry=np.array(["Y"] * n_rows, dtype=object),
    )
    return Design(
        name=f"synth{cells}", node_names=names, width=nodes_w, height=nodes_h, terminal=term,
        terminal_ni=np.zeros(n, bool), net_names=np.array([f"n{i}" for i in range(cells)], dtype=object),
        net_start=np.concatenate([[0], np.cumsum(deg)]).astype(np.int64), pin_node=pin_node.astype(np.int64),
        pin_dx=np.zeros(len(pin_node)), pin_dy=np.zeros(len(pin_node)), pin_dir=np.zeros(len(pin_node), np.int8),
        net_weight=np.ones(cells), rows=rows, placement=Placement(x, y, np.zeros(n, np.int8), np.zeros(n, bool)),
    )


@pytest.fixture
def make_design():
    return build_design


@pytest.fixture
def make_synthetic():
    return synthetic_design
