"""Small random designs built in memory (rows, cells, fixed macros, pads, local nets)."""

from __future__ import annotations

import numpy as np

from flow.design import Design, Placement, Rows


def tiny_design(cells: int = 300, macros: int = 2, pads: int = 16, rows: int = 16, sites: int = 120,
                row_h: float = 10.0, util: float = 0.6, seed: int = 0, nets: int | None = None) -> Design:
    """A random design; cell widths are whole sites, widths scaled to reach `util` of the free rows."""
    rng = np.random.default_rng(seed)
    core_w, core_h = float(sites), rows * row_h
    # macros: fixed terminals inside the core, on the row grid, not overlapping (placed on a coarse grid)
    mw = np.full(macros, round(sites * 0.15))
    mh = np.full(macros, 3 * row_h)
    slots = rng.permutation(4)[:macros]
    mx = np.array([(s % 2) * sites * 0.5 + sites * 0.15 for s in slots], float)
    my = np.array([(s // 2) * core_h * 0.5 + row_h * 2 for s in slots], float)
    free = core_w * core_h - float((mw * mh).sum())
    cw = rng.integers(1, 5, cells).astype(float)
    cw = np.maximum(1, np.round(cw * (util * free / row_h) / cw.sum()))
    n = cells + macros + pads
    width = np.concatenate([cw, mw, np.ones(pads)])
    height = np.concatenate([np.full(cells, row_h), mh, np.ones(pads)])
    terminal = np.r_[np.zeros(cells, bool), np.ones(macros + pads, bool)]
    t = rng.uniform(0, 1, pads)
    side = rng.integers(0, 4, pads)
    px = np.where(side == 0, -1.0, np.where(side == 1, core_w, t * core_w))
    py = np.where(side == 2, -1.0, np.where(side == 3, core_h, t * core_h))
    x = np.concatenate([rng.uniform(0, core_w, cells), mx, px])
    y = np.concatenate([rng.uniform(0, core_h, cells), my, py])
    # nets: a random anchor node and 1..4 nodes near it in index order (locality)
    m = nets or int(cells * 1.1)
    deg = rng.integers(2, 6, m)
    anchor = rng.integers(0, n, m)
    pins = []
    for a, k in zip(anchor, deg, strict=True):
        pins.append(np.unique(np.clip(a + rng.integers(-8, 9, k), 0, n - 1)))
    pins = [p if len(p) >= 2 else np.array([p[0], (p[0] + 1) % n]) for p in pins]
    start = np.concatenate([[0], np.cumsum([len(p) for p in pins])]).astype(np.int64)
    pin_node = np.concatenate(pins).astype(np.int64)
    dx = rng.uniform(-0.4, 0.4, len(pin_node)) * width[pin_node]
    dy = rng.uniform(-0.4, 0.4, len(pin_node)) * height[pin_node]
    r = Rows(y=np.arange(rows) * row_h, height=np.full(rows, row_h), site_width=np.ones(rows),
             site_spacing=np.ones(rows), x0=np.zeros(rows), num_sites=np.full(rows, sites, np.int64),
             orient=np.zeros(rows, np.int8), symmetry=np.array(["Y"] * rows, dtype=object))
    pl = Placement(x, y, np.zeros(n, np.int8), np.zeros(n, bool))
    return Design(
        name=f"tiny{seed}", node_names=np.array([f"o{i}" for i in range(n)], dtype=object), width=width,
        height=height, terminal=terminal, terminal_ni=np.zeros(n, bool),
        net_names=np.array([f"n{i}" for i in range(m)], dtype=object), net_start=start, pin_node=pin_node,
        pin_dx=dx, pin_dy=dy, pin_dir=np.zeros(len(pin_node), np.int8), net_weight=np.ones(m), rows=r,
        placement=pl,
    )


def random_legal(design: Design, seed: int = 0) -> Placement:
    """A random legal placement of the movable cells: random row order, cells packed in random gaps."""
    from flow.placer.legalize import legalize_cells

    rng = np.random.default_rng(seed)
    p = design.placement.copy()
    cells = np.flatnonzero(design.cell_mask & design.movable)
    xl, yl, xh, yh = design.core
    p.x[cells] = rng.uniform(xl, xh, len(cells))
    p.y[cells] = rng.uniform(yl, yh, len(cells))
    lg = legalize_cells(design, p, cells)
    p.x[cells], p.y[cells] = lg.x, lg.y
    return p
