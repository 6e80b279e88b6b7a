"""Density overflow on a bin grid over the core, as DREAMPlace defines it.

overflow = sum over bins of max(0, movable area in bin - target * (bin area - fixed area in bin))
           / total movable area.

Movable and fixed areas are exact rectangle-bin overlaps (each node is expanded over the bins it
touches and accumulated with ``np.bincount``). Fixed = fixed objects that block (in-core macros and
obstacles; not pads outside the core, not ``terminal_NI``); fixed area per bin is capped at the bin area.
"""

from __future__ import annotations

import math

import numpy as np

from flow.design import Design, Placement


def default_bins(design: Design) -> int:
    """Bins per side: the power of two at or above sqrt(nodes), between 16 and 512 (512 on adaptec1)."""
    n = max(design.num_nodes, 1)
    return int(min(512, max(16, 2 ** math.ceil(math.log2(math.sqrt(n))))))


def bin_area_map(
    x: np.ndarray, y: np.ndarray, w: np.ndarray, h: np.ndarray, box: tuple[float, float, float, float], nx: int, ny: int
) -> np.ndarray:
    """(nx, ny) map of the exact area of the rectangles inside each bin of `box` (parts outside are lost)."""
    xl, yl, xh, yh = box
    bw, bh = (xh - xl) / nx, (yh - yl) / ny
    x0, x1 = np.clip(x, xl, xh), np.clip(x + w, xl, xh)
    y0, y1 = np.clip(y, yl, yh), np.clip(y + h, yl, yh)
    keep = (x1 > x0) & (y1 > y0)
    x0, x1, y0, y1 = x0[keep], x1[keep], y0[keep], y1[keep]
    ix0 = np.clip(np.floor((x0 - xl) / bw).astype(np.int64), 0, nx - 1)
    ix1 = np.clip(np.ceil((x1 - xl) / bw).astype(np.int64) - 1, ix0, nx - 1)
    iy0 = np.clip(np.floor((y0 - yl) / bh).astype(np.int64), 0, ny - 1)
    iy1 = np.clip(np.ceil((y1 - yl) / bh).astype(np.int64) - 1, iy0, ny - 1)
    cx, cy = ix1 - ix0 + 1, iy1 - iy0 + 1
    count = cx * cy
    item = np.repeat(np.arange(len(x0)), count)
    local = np.arange(len(item)) - np.repeat(np.cumsum(count) - count, count)
    ix = ix0[item] + local // cy[item]
    iy = iy0[item] + local % cy[item]
    bx0 = xl + ix * bw
    by0 = yl + iy * bh
    ox = np.minimum(x1[item], bx0 + bw) - np.maximum(x0[item], bx0)
    oy = np.minimum(y1[item], by0 + bh) - np.maximum(y0[item], by0)
    a = np.clip(ox, 0, None) * np.clip(oy, 0, None)
    return np.bincount(ix * ny + iy, weights=a, minlength=nx * ny).reshape(nx, ny)


def density_maps(
    design: Design, placement: Placement | None = None, bins: int | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """(movable area map, fixed area map capped at the bin area, bin area) on a bins x bins grid."""
    d = design
    p = d.placement if placement is None else placement
    nb = int(bins) if bins else default_bins(d)
    box = d.core
    w, h = d.oriented_size(p.orient)
    fixed = d.fixed
    blocking = fixed & ~d.pad_mask & ~d.terminal_ni
    mov = bin_area_map(p.x[~fixed], p.y[~fixed], w[~fixed], h[~fixed], box, nb, nb)
    fix = bin_area_map(p.x[blocking], p.y[blocking], w[blocking], h[blocking], box, nb, nb)
    bin_area = (box[2] - box[0]) * (box[3] - box[1]) / (nb * nb)
    return mov, np.minimum(fix, bin_area), bin_area


def density_overflow(
    design: Design, placement: Placement | None = None, bins: int | None = None, target: float = 1.0
) -> float:
    """DREAMPlace's density overflow (0 = no bin over target; see the module docstring)."""
    d = design
    p = d.placement if placement is None else placement
    mov, fix, bin_area = density_maps(d, p, bins)
    movable = ~d.fixed
    w, h = d.oriented_size(p.orient)
    total = float((w * h)[movable].sum())
    if total <= 0:
        return 0.0
    return float(np.clip(mov - target * (bin_area - fix), 0, None).sum() / total)
