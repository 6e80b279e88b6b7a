"""Geometry for generated designs: rows, macro packing, row packing of std cells, pads on the boundary.

Everything works in integer site / row units and is vectorised with numpy, except loops over rows,
row segments and macros (thousands, never one iteration per std cell).
"""

from __future__ import annotations

import numpy as np

from flow.design import Rows
from flow.errors import PlacementError


def make_rows(num_rows: int, num_sites: int, row_height: float, x0: float = 0.0, y0: float = 0.0) -> Rows:
    """`num_rows` identical rows of `num_sites` unit sites, stacked from (x0, y0)."""
    n = int(num_rows)
    return Rows(
        y=y0 + row_height * np.arange(n, dtype=np.float64),
        height=np.full(n, float(row_height)),
        site_width=np.ones(n),
        site_spacing=np.ones(n),
        x0=np.full(n, float(x0)),
        num_sites=np.full(n, int(num_sites), dtype=np.int64),
        orient=np.zeros(n, dtype=np.int8),
        symmetry=np.full(n, "Y", dtype=object),
    )


def place_macros(
    rng: np.random.Generator,
    width: np.ndarray,
    height: np.ndarray,
    core: tuple[float, float, float, float],
    row_height: float,
    obstacles: np.ndarray | None = None,
    tries: int = 256,
    gap: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Lower-left positions for macros without overlap (with each other and `obstacles`).

    Macros are placed largest first at random candidates snapped to integer sites and row
    boundaries; `obstacles` is an (n, 4) array of boxes (xl, yl, xh, yh) already taken. Raises
    PlacementError when a macro finds no free spot.
    """
    xl, yl, xh, yh = core
    n = len(width)
    x = np.zeros(n)
    y = np.zeros(n)
    boxes = np.zeros((0, 4)) if obstacles is None else np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
    placed = [boxes]
    nrows = int(round((yh - yl) / row_height))
    for i in np.argsort(-(width * height), kind="stable"):
        w, h = float(width[i]), float(height[i])
        max_x = int(np.floor(xh - w - xl))
        max_r = int(np.floor((yh - h - yl) / row_height))
        if max_x < 0 or max_r < 0 or nrows == 0:
            raise PlacementError(f"macro {i} ({w:g} x {h:g}) does not fit in the core")
        taken = np.concatenate(placed) if len(placed) > 1 else placed[0]
        ok_any = False
        for _ in range(8):  # a few batches of candidates
            cx = xl + rng.integers(0, max_x + 1, size=tries)
            cy = yl + row_height * rng.integers(0, max_r + 1, size=tries)
            if len(taken):
                sep = (
                    (cx[:, None] + w + gap <= taken[None, :, 0])
                    | (cx[:, None] >= taken[None, :, 2] + gap)
                    | (cy[:, None] + h + gap <= taken[None, :, 1])
                    | (cy[:, None] >= taken[None, :, 3] + gap)
                )
                ok = sep.all(axis=1)
            else:
                ok = np.ones(tries, dtype=bool)
            if ok.any():
                k = int(np.argmax(ok))
                x[i], y[i] = cx[k], cy[k]
                ok_any = True
                break
        if not ok_any:
            raise PlacementError(f"no free spot for macro {i} ({w:g} x {h:g}) after {8 * tries} tries")
        placed.append(np.array([[x[i], y[i], x[i] + w, y[i] + h]]))
    return x, y


def free_segments(rows: Rows, boxes: np.ndarray, min_sites: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Free stretches of every row, as (row index, first site, number of sites).

    A site is blocked when a box (xl, yl, xh, yh) overlaps the row's y-span and the site's x-span
    with positive area. Segments shorter than `min_sites` are dropped.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    out_r, out_s, out_n = [], [], []
    ry0, ry1 = rows.y, rows.y + rows.height
    for r in range(len(rows)):
        sp, x0, ns = float(rows.site_spacing[r]), float(rows.x0[r]), int(rows.num_sites[r])
        hit = (boxes[:, 1] < ry1[r]) & (boxes[:, 3] > ry0[r]) & (boxes[:, 2] > x0) & (boxes[:, 0] < x0 + ns * sp)
        b = boxes[hit]
        if len(b):
            # blocked site ranges [a, e) in site units
            a = np.clip(np.floor((b[:, 0] - x0) / sp + 1e-9), 0, ns).astype(np.int64)
            e = np.clip(np.ceil((b[:, 2] - x0) / sp - 1e-9), 0, ns).astype(np.int64)
            order = np.argsort(a, kind="stable")
            a, e = a[order], np.maximum.accumulate(e[order])
            starts = np.concatenate([[0], e])
            ends = np.concatenate([a, [ns]])
            keep = ends - starts >= max(min_sites, 1)
            s, n = starts[keep], (ends - starts)[keep]
        else:
            s, n = np.array([0]), np.array([ns])
        out_r.append(np.full(len(s), r))
        out_s.append(s)
        out_n.append(n)
    cat = np.concatenate
    return cat(out_r).astype(np.int64), cat(out_s).astype(np.int64), cat(out_n).astype(np.int64)


def pack_cells(
    rows: Rows, cell_sites: np.ndarray, boxes: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Legal lower-left positions for std cells (`cell_sites` = widths in sites), spread over all
    free row segments around `boxes`, in a random order, with the slack shared out as gaps.

    Returns (x, y). Raises PlacementError when the cells do not fit.
    """
    cell_sites = np.asarray(cell_sites, dtype=np.int64)
    n = len(cell_sites)
    if n == 0:
        return np.zeros(0), np.zeros(0)
    wmax = int(cell_sites.max())
    seg_r, seg_s, seg_n = free_segments(rows, boxes, min_sites=wmax)
    cap = seg_n.astype(np.float64)
    total_cap, total_w = float(cap.sum()), float(cell_sites.sum())
    if total_w > total_cap:
        raise PlacementError(f"std cells need {total_w:.0f} sites but the free rows hold {total_cap:.0f}")
    order = rng.permutation(n)
    w = cell_sites[order]
    cum = np.concatenate([[0.0], np.cumsum(w, dtype=np.float64)])
    ideal = np.cumsum(cap) * (total_w / total_cap)  # where the fill should stand after each segment
    seg_of = np.empty(n, dtype=np.int64)
    ptr = 0
    nseg = len(cap)
    for j in range(nseg):  # one step per row segment
        if ptr >= n:
            break
        limit = min(cum[ptr] + seg_n[j], ideal[j] + 0.5 * wmax) if j < nseg - 1 else cum[ptr] + seg_n[j]
        end = int(np.searchsorted(cum, limit, side="right")) - 1
        end = max(ptr, min(end, n))
        seg_of[ptr:end] = j
        ptr = end
    if ptr < n:  # rounding left a tail: fill the remaining capacity greedily
        used = np.bincount(seg_of[:ptr], weights=w[:ptr], minlength=nseg)
        for j in np.argsort(used - cap):
            if ptr >= n:
                break
            room = cap[j] - used[j]
            end = int(np.searchsorted(cum, cum[ptr] + room, side="right")) - 1
            end = max(ptr, min(end, n))
            seg_of[ptr:end] = j
            used[j] += cum[end] - cum[ptr]
            ptr = end
        if ptr < n:
            raise PlacementError(f"row packing could not fit {n - ptr} std cells (segments too fragmented)")
    # cells of one segment sorted by segment (stable keeps their order), positions with spread gaps
    srt = np.argsort(seg_of, kind="stable")
    seg_sorted = seg_of[srt]
    w_sorted = w[srt]
    first = np.searchsorted(seg_sorted, np.arange(nseg), side="left")
    count = np.bincount(seg_sorted, minlength=nseg)
    csum = np.concatenate([[0], np.cumsum(w_sorted)])
    local_start = csum[:-1] - csum[first[seg_sorted]]
    rank = np.arange(n) - first[seg_sorted]
    used = np.bincount(seg_sorted, weights=w_sorted, minlength=nseg).astype(np.int64)
    slack = seg_n - used
    if (slack < 0).any():
        raise PlacementError("internal error: a row segment overflowed")
    # gap before the k-th cell of a segment: slack * (k + 1) // (count + 1), nondecreasing in k
    gap = (slack[seg_sorted] * (rank + 1)) // (count[seg_sorted] + 1)
    site = seg_s[seg_sorted] + local_start + gap.astype(np.int64)
    r = seg_r[seg_sorted]
    xs = rows.x0[r] + site * rows.site_spacing[r]
    ys = rows.y[r]
    x = np.empty(n)
    y = np.empty(n)
    x[order[srt]] = xs
    y[order[srt]] = ys
    return x, y


def ring_pads(
    rng: np.random.Generator, num: int, core: tuple[float, float, float, float], size: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Lower-left positions of `num` pads of `size` x `size` just outside the core, spread round
    its boundary (integer coordinates, distinct perimeter slots)."""
    xl, yl, xh, yh = core
    wdt, hgt = int(xh - xl), int(yh - yl)
    perim = 2 * (wdt + hgt)
    if num == 0:
        return np.zeros(0), np.zeros(0)
    if num > perim:
        raise PlacementError(f"{num} pads do not fit round a core of perimeter {perim}")
    base = (np.arange(num) * perim) // num
    jitter = rng.integers(0, max(perim // num, 1), size=num)
    t = (base + jitter + int(rng.integers(0, perim))) % perim
    x = np.empty(num)
    y = np.empty(num)
    b = t < wdt  # bottom, left to right
    x[b], y[b] = xl + t[b], yl - size
    r = (t >= wdt) & (t < wdt + hgt)  # right, bottom to top
    x[r], y[r] = xh, yl + (t[r] - wdt)
    tp = (t >= wdt + hgt) & (t < 2 * wdt + hgt)  # top, right to left
    x[tp], y[tp] = xh - (t[tp] - wdt - hgt) - size, yh
    lf = t >= 2 * wdt + hgt  # left, top to bottom
    x[lf], y[lf] = xl - size, yh - (t[lf] - 2 * wdt - hgt) - size
    return x, y
