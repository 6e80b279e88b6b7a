"""Exact half-perimeter wirelength.

Pin position = lower-left + half the oriented size + the oriented centre-relative offset. Nets with
fewer than 2 pins contribute nothing. Vectorised with ``np.maximum.reduceat`` over the CSR nets.
"""

from __future__ import annotations

import numpy as np

from flow.design import ORIENT_CODE, Design, Placement


def oriented_offsets(dx: np.ndarray, dy: np.ndarray, orient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotate / flip centre-relative pin offsets by each pin's node orientation.

    N (dx, dy); S (-dx, -dy); E (dy, -dx); W (-dy, dx); FN (-dx, dy); FS (dx, -dy);
    FE (-dy, -dx); FW (dy, dx).
    """
    ox, oy = dx.copy(), dy.copy()
    table = {
        "S": (-dx, -dy),
        "E": (dy, -dx),
        "W": (-dy, dx),
        "FN": (-dx, dy),
        "FS": (dx, -dy),
        "FE": (-dy, -dx),
        "FW": (dy, dx),
    }
    for name, (tx, ty) in table.items():
        sel = orient == ORIENT_CODE[name]
        if sel.any():
            ox[sel], oy[sel] = tx[sel], ty[sel]
    return ox, oy


def pin_positions(design: Design, placement: Placement | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Absolute (x, y) of every pin."""
    p = design.placement if placement is None else placement
    w, h = design.oriented_size(p.orient)
    node = design.pin_node
    ox, oy = oriented_offsets(design.pin_dx, design.pin_dy, p.orient[node])
    return p.x[node] + 0.5 * w[node] + ox, p.y[node] + 0.5 * h[node] + oy


def net_hpwl(design: Design, placement: Placement | None = None, pins: tuple | None = None) -> np.ndarray:
    """HPWL of every net (0 for nets with < 2 pins)."""
    px, py = pin_positions(design, placement) if pins is None else pins
    start = design.net_start
    deg = np.diff(start)
    out = np.zeros(design.num_nets)
    live = deg >= 1
    if not live.any():
        return out
    s = start[:-1][live]
    out[live] = (
        np.maximum.reduceat(px, s)
        - np.minimum.reduceat(px, s)
        + np.maximum.reduceat(py, s)
        - np.minimum.reduceat(py, s)
    )
    out[deg < 2] = 0.0
    return out


def hpwl(design: Design, placement: Placement | None = None, weighted: bool = False) -> float:
    """Total HPWL; `weighted` multiplies each net by its `.wts` net weight."""
    per_net = net_hpwl(design, placement)
    return float((per_net * design.net_weight).sum() if weighted else per_net.sum())


def macro_hpwl(design: Design, placement: Placement | None = None) -> float:
    """Macro-level HPWL as MaskPlace / WireMask-BBO report it: nets restricted to macro and pad
    pins, counted when at least 2 such pins remain (std-cell pins dropped)."""
    keep = np.isin(design.kind[design.pin_node], (1, 2))
    px, py = pin_positions(design, placement)
    net = design.pin_net[keep]
    if not keep.any():
        return 0.0
    counts = np.bincount(net, minlength=design.num_nets)
    start = np.concatenate([[0], np.cumsum(counts)])
    x, y = px[keep], py[keep]  # pins are already grouped by net (CSR order)
    live = counts >= 2
    s = start[:-1][live]
    if len(s) == 0:
        return 0.0
    nz = counts > 0
    s_all = start[:-1][nz]
    span = (
        np.maximum.reduceat(x, s_all)
        - np.minimum.reduceat(x, s_all)
        + np.maximum.reduceat(y, s_all)
        - np.minimum.reduceat(y, s_all)
    )
    return float(span[live[nz]].sum())
