"""Per-net bounding boxes of detailed placement: each net's bbox of the pins not on the moving nodes (the
"others' bbox" every move prices against) and the weighted HPWL. Two backends, the same arrays (the numpy
reference is tested against the numba kernel in tests/placer/test_kernels.py)."""

from __future__ import annotations

import math

import numpy as np

from flow.placer.ops.cellnets import CellNets
from flow.placer.ops.jit import kernel, prange

Box = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def others_bbox_numpy(nl: CellNets, x: np.ndarray, y: np.ndarray, moving_node: np.ndarray) -> Box:
    """Per net (lox, hix, loy, hiy) of the pins NOT on moving nodes (+inf/-inf when none)."""
    px, py = nl.pins_xy(x, y)
    mv = moving_node[nl.node]
    s = nl.start
    lox = np.minimum.reduceat(np.where(mv, np.inf, px), s)
    hix = np.maximum.reduceat(np.where(mv, -np.inf, px), s)
    loy = np.minimum.reduceat(np.where(mv, np.inf, py), s)
    hiy = np.maximum.reduceat(np.where(mv, -np.inf, py), s)
    return lox, hix, loy, hiy


def hpwl_numpy(nl: CellNets, x: np.ndarray, y: np.ndarray) -> float:
    """The weighted HPWL of the nets."""
    px, py = nl.pins_xy(x, y)
    s = nl.start
    span = (np.maximum.reduceat(px, s) - np.minimum.reduceat(px, s)
            + np.maximum.reduceat(py, s) - np.minimum.reduceat(py, s))
    return float((span * nl.weight).sum())


def others_bbox_numba(nl: CellNets, x: np.ndarray, y: np.ndarray, moving_node: np.ndarray) -> Box:
    """`others_bbox_numpy` by the kernel."""
    box = tuple(np.empty(nl.n_nets) for _ in range(4))
    _others_bbox(x, y, nl.node, nl.ax, nl.ay, nl.start, moving_node, *box)
    return box


def hpwl_numba(nl: CellNets, x: np.ndarray, y: np.ndarray) -> float:
    """`hpwl_numpy` from the nets' bboxes in one pass, the same sum."""
    lox, hix, loy, hiy = others_bbox_numba(nl, x, y, np.zeros(nl.n_nodes, bool))
    return float(((hix - lox + hiy - loy) * nl.weight).sum())


def _others_bbox(x, y, node, ax, ay, start, moving, lox, hix, loy, hiy):
    """Per net (pins start[k]:start[k+1] at node + anchor) the bbox of the pins not on moving nodes
    (+inf/-inf when none): `others_bbox_numpy` in one pass over the pins."""
    n_net = len(start)
    n_pin = len(node)
    for k in prange(n_net):
        b = start[k + 1] if k + 1 < n_net else n_pin
        lx, hx, ly, hy = math.inf, -math.inf, math.inf, -math.inf
        for t in range(start[k], b):
            v = node[t]
            if moving[v]:
                continue
            px = x[v] + ax[t]
            py = y[v] + ay[t]
            lx = min(lx, px)
            hx = max(hx, px)
            ly = min(ly, py)
            hy = max(hy, py)
        lox[k], hix[k], loy[k], hiy[k] = lx, hx, ly, hy


_others_bbox = kernel(_others_bbox, parallel=True)
