"""The stand-in's placement: movable row-height cells packed into the free row segments. numpy only."""

from __future__ import annotations

import numpy as np


class AssertFailure(Exception):
    pass


def free_segments(rows, bx, by, bw, bh):
    """(row index, xl, xh) of every row segment not covered by a blockage box."""
    segs = []
    for r, row in enumerate(rows):
        y0, y1 = row["y"], row["y"] + row["h"]
        x0, x1 = row["x0"], row["x0"] + row["n"] * row["s"]
        hit = (by < y1) & (by + bh > y0) & (bx < x1) & (bx + bw > x0)
        cur = x0
        for i in np.argsort(bx[hit], kind="stable"):
            lo, hi = bx[hit][i], bx[hit][i] + bw[hit][i]
            if lo > cur:
                segs.append((r, cur, min(lo, x1)))
            cur = max(cur, hi)
        if cur < x1:
            segs.append((r, cur, x1))
    return segs


def macro_overlaps(x, y, w, h, mov, fix):
    """(i, j) pairs where a movable macro i overlaps a macro or fixed object j (its macro legalizer's check)."""
    if len(mov) == 0:
        return []
    other = np.concatenate([mov, fix])
    ox = np.minimum(x[mov, None] + w[mov, None], x[other] + w[other]) - np.maximum(x[mov, None], x[other])
    oy = np.minimum(y[mov, None] + h[mov, None], y[other] + h[other]) - np.maximum(y[mov, None], y[other])
    hit = (ox > 0) & (oy > 0) & (mov[:, None] != other[None, :])
    a, b = np.nonzero(hit)
    pairs = zip(mov[a].tolist(), other[b].tolist(), strict=True)
    movable = set(mov.tolist())
    return [(i, j) for i, j in pairs if i < j or j not in movable]


def place(db, seed):
    """Positions (x, y), the orientation of each node and whether every movable cell found room."""
    w, h, fixed = db["w"], db["h"], db["fixed"]
    rows = db["rows"]
    rh, s = rows[0]["h"], rows[0]["s"]
    yl = min(r["y"] for r in rows)
    movable = ~fixed
    cell = movable & (np.abs(h - rh) < 1e-9)
    macro = movable & (h > rh + 1e-9)
    odd = movable & ~cell & ~macro
    if odd.any():
        i = int(np.flatnonzero(odd)[0])
        raise AssertFailure(
            f"abacus_legalize: Assertion `node_size_y == row_height' failed: movable node {i} "
            f"({db['names'][i]}) height {h[i]:g}, row height {rh:g}"
        )
    x, y = db["x"].copy(), db["y"].copy()
    # movable macros stay where they are, snapped to the site/row grid (stand-in simplification)
    x0 = min(r["x0"] for r in rows)
    x[macro] = x0 + np.round((x[macro] - x0) / s) * s
    y[macro] = yl + np.round((y[macro] - yl) / rh) * rh
    overlaps = macro_overlaps(x, y, w, h, np.flatnonzero(macro), np.flatnonzero(fixed & (w * h > 0)))
    block = (fixed | macro) & (w * h > 0)
    segs = free_segments(rows, x[block], y[block], w[block], h[block])
    cells = np.flatnonzero(cell)
    cells = cells[np.random.default_rng(seed).permutation(len(cells))]
    cw = np.ceil(w[cells] / s - 1e-9) * s
    orient = list(db["orient"])
    k = 0
    for r, lo, hi in segs:
        if k >= len(cells):
            break
        lo = x0 + np.ceil((lo - x0) / s - 1e-9) * s
        hi = x0 + np.floor((hi - x0) / s + 1e-9) * s
        c = np.cumsum(cw[k:])
        take = int(np.searchsorted(c, hi - lo + 1e-9, side="right"))
        if take == 0:
            continue
        idx = cells[k : k + take]
        x[idx] = lo + c[:take] - cw[k : k + take]
        y[idx] = rows[r]["y"]
        for i in idx.tolist():
            orient[i] = "FS" if r % 2 else "N"
        k += take
    return x, y, orient, k == len(cells), overlaps


def hpwl(db, x, y):
    """Net-weighted HPWL as DREAMPlace logs it: pins at centre + offset, nets on one node skipped."""
    w, h = db["w"], db["h"]
    start, node = db["net_start"], db["pin_node"]
    px = x[node] + w[node] / 2 + db["dx"]
    py = y[node] + h[node] / 2 + db["dy"]
    deg = np.diff(start)
    ok = deg >= 2
    if not ok.any():
        return 0.0
    s = start[:-1][ok]
    span_x = np.maximum.reduceat(px, s) - np.minimum.reduceat(px, s)
    span_y = np.maximum.reduceat(py, s) - np.minimum.reduceat(py, s)
    # reduceat over non-empty consecutive segments: only valid where the next start is the net's end
    ends = start[1:][ok]
    nxt = np.append(s[1:], len(px))
    valid = nxt == ends
    one_node = np.maximum.reduceat(node, s) == np.minimum.reduceat(node, s)
    keep = valid & ~one_node
    return float(((span_x + span_y) * db["net_weight"][ok])[keep].sum())
