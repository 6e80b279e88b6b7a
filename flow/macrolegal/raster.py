"""A coarse occupancy raster of the core for the greedy fallback: free-spot queries by a 2-D prefix
sum over a window around the target, growing until a spot is found.

Cells are a whole number of sites by a whole number of rows; a cell counts as occupied when any
object touches its interior and a macro covers whole cells, so a spot the raster calls free is free
(conservative: in a tight packing it may miss spots, the exact search then takes over).
"""

from __future__ import annotations

import math

import numpy as np

from flow.macrolegal.geometry import EPS, Grid


class Raster:
    def __init__(self, g: Grid, max_cells: int = 2048):
        self.g = g
        width, height = g.xh - g.x0, g.yh - g.y0
        self.kx = max(1, math.ceil(width / g.sx / max_cells))
        self.ky = max(1, math.ceil(height / g.sy / max_cells))
        self.px, self.py = self.kx * g.sx, self.ky * g.sy
        self.nx = int(math.floor(width / self.px + EPS))
        self.ny = int(math.floor(height / self.py + EPS))
        self.occ = np.zeros((self.nx, self.ny), dtype=bool)

    def mark(self, x: np.ndarray, y: np.ndarray, w: np.ndarray, h: np.ndarray) -> None:
        """Occupy every cell the boxes touch."""
        g = self.g
        i0 = np.clip(np.floor((np.asarray(x) - g.x0) / self.px + EPS).astype(int), 0, self.nx)
        i1 = np.clip(np.ceil((np.asarray(x) + w - g.x0) / self.px - EPS).astype(int), 0, self.nx)
        j0 = np.clip(np.floor((np.asarray(y) - g.y0) / self.py + EPS).astype(int), 0, self.ny)
        j1 = np.clip(np.ceil((np.asarray(y) + h - g.y0) / self.py - EPS).astype(int), 0, self.ny)
        for a, b, c, d in zip(i0.tolist(), i1.tolist(), j0.tolist(), j1.tolist(), strict=True):
            self.occ[a:b, c:d] = True

    def find(self, w: float, h: float, tx: float, ty: float) -> tuple[float, float] | None:
        """Lower-left (x, y), on the site/row grid, of a free spot near (tx, ty); None if the raster
        has none."""
        g = self.g
        a = max(1, math.ceil(w / self.px - EPS))
        b = max(1, math.ceil(h / self.py - EPS))
        if a > self.nx or b > self.ny:
            return None
        ti = (tx - g.x0) / self.px
        tj = (ty - g.y0) / self.py
        r = max(a, b)
        while True:
            i0, i1 = max(0, int(ti) - r), min(self.nx - a, int(ti) + r) + 1
            j0, j1 = max(0, int(tj) - r), min(self.ny - b, int(tj) + r) + 1
            if i1 > i0 and j1 > j0:
                win = self.occ[i0 : i1 - 1 + a, j0 : j1 - 1 + b]
                s = np.zeros((win.shape[0] + 1, win.shape[1] + 1), dtype=np.int32)
                np.cumsum(np.cumsum(win, axis=0, dtype=np.int32), axis=1, out=s[1:, 1:])
                cnt = s[a:, b:] - s[:-a, b:] - s[a:, :-b] + s[:-a, :-b]
                free = np.argwhere(cnt == 0)
                if len(free):
                    ci, cj = free[:, 0] + i0, free[:, 1] + j0
                    cost = np.abs(ci * self.px + g.x0 - tx) + np.abs(cj * self.py + g.y0 - ty)
                    k = int(np.argmin(cost))
                    return g.x0 + ci[k] * self.px, g.y0 + cj[k] * self.py
            if i0 == 0 and j0 == 0 and i1 == self.nx - a + 1 and j1 == self.ny - b + 1:
                return None
            r *= 2
