"""Synthetic macro-only designs (no netlist) for the legalizer tests and benchmark."""

from __future__ import annotations

import numpy as np

from flow.design import Design, Placement, Rows


def macro_design(
    w: np.ndarray,
    h: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    core: tuple[float, float] = (1000.0, 1000.0),
    row_h: float = 10.0,
    site: float = 1.0,
    fixed: np.ndarray | None = None,
) -> Design:
    """Rows over [0, W] x [0, H]; nodes are the given boxes (all taller than a row -> macros)."""
    n = len(w)
    W, H = core
    nrows = int(round(H / row_h))
    rows = Rows(
        y=np.arange(nrows) * row_h,
        height=np.full(nrows, row_h),
        site_width=np.full(nrows, site),
        site_spacing=np.full(nrows, site),
        x0=np.zeros(nrows),
        num_sites=np.full(nrows, int(round(W / site)), dtype=np.int64),
        orient=np.zeros(nrows, np.int8),
        symmetry=np.array(["Y"] * nrows, dtype=object),
    )
    fixed = np.zeros(n, bool) if fixed is None else np.asarray(fixed, bool)
    pl = Placement(np.asarray(x, float), np.asarray(y, float), np.zeros(n, np.int8), fixed.copy())
    return Design(
        name="synth",
        node_names=np.array([f"m{i}" for i in range(n)], dtype=object),
        width=np.asarray(w, float),
        height=np.asarray(h, float),
        terminal=fixed.copy(),
        terminal_ni=np.zeros(n, bool),
        net_names=np.zeros(0, dtype=object),
        net_start=np.zeros(1, np.int64),
        pin_node=np.zeros(0, np.int64),
        pin_dx=np.zeros(0),
        pin_dy=np.zeros(0),
        pin_dir=np.zeros(0, np.int8),
        net_weight=np.zeros(0),
        rows=rows,
        placement=pl,
    )


def random_macros(n: int, seed: int, util: float = 0.4, core: float = 1000.0, row_h: float = 10.0) -> Design:
    """`n` macros of random sizes covering `util` of a square core, at random (overlapping) spots."""
    rng = np.random.default_rng(seed)
    side = np.sqrt(util * core * core / n)
    w = np.maximum(row_h * 1.5, rng.uniform(0.5, 1.5, n) * side)
    h = np.maximum(row_h * 1.5, rng.uniform(0.5, 1.5, n) * side)
    scale = np.sqrt(util * core * core / (w * h).sum())
    w, h = np.round(w * scale, 1), np.maximum(row_h * 1.2, np.round(h * scale, 1))
    x = rng.uniform(0, core - w)
    y = rng.uniform(0, core - h)
    return macro_design(w, h, x, y, (core, core), row_h)
