"""An independent legality check of a reference placement (used by the generator tests)."""

from __future__ import annotations

import numpy as np

from flow.design import Design, Placement


def violations(design: Design, placement: Placement) -> dict[str, int]:
    """Counts of: cells off rows / sites, movable objects outside the core, overlapping pairs among
    objects in the core (in sites), pads inside the core. Exact when objects sit on row
    boundaries, as generated ones do."""
    d, p = design, placement
    xl, yl, xh, yh = d.core
    w, h = d.width, d.height
    kind = d.kind
    cell, pad = kind == 0, kind == 2
    rows = d.rows
    out: dict[str, int] = {}
    # cells: y on a row coordinate, x on that row's site grid
    r = np.searchsorted(rows.y, p.y[cell])
    r = np.clip(r, 0, len(rows) - 1)
    on_row = rows.y[r] == p.y[cell]
    site = (p.x[cell] - rows.x0[r]) / rows.site_spacing[r]
    on_site = (site == np.round(site)) & (site >= 0) & (p.x[cell] + w[cell] <= rows.x1[r])
    out["cells_off_row"] = int((~on_row).sum())
    out["cells_off_site"] = int((~on_site).sum())
    inside = (p.x >= xl) & (p.y >= yl) & (p.x + w <= xh) & (p.y + h <= yh)
    out["outside_core"] = int((~inside & ~pad).sum())
    out["pads_inside_core"] = int((pad & (p.x + w > xl) & (p.x < xh) & (p.y + h > yl) & (p.y < yh)).sum())
    # overlaps: rasterise every in-core object onto the (row, site) grid with a difference array
    sp, x0 = float(rows.site_spacing[0]), float(rows.x0.min())
    nsites = int(np.ceil((xh - x0) / sp)) + 1
    idx = np.flatnonzero(~pad & (w * h > 0) & inside)
    r0 = np.searchsorted(rows.y + rows.height, p.y[idx], side="right")
    r1 = np.searchsorted(rows.y, p.y[idx] + h[idx], side="left")
    nr = np.maximum(r1 - r0, 0)
    obj = np.repeat(np.arange(len(idx)), nr)
    rr = np.repeat(r0, nr) + (np.arange(nr.sum()) - np.repeat(np.cumsum(nr) - nr, nr))
    s0 = np.floor((p.x[idx] - x0) / sp + 1e-9).astype(np.int64)[obj]
    s1 = np.ceil((p.x[idx] + w[idx] - x0) / sp - 1e-9).astype(np.int64)[obj]
    grid = np.zeros((len(rows), nsites + 1), dtype=np.int32)
    np.add.at(grid, (rr, s0), 1)
    np.add.at(grid, (rr, s1), -1)
    out["overlap_sites"] = int((np.cumsum(grid, axis=1) > 1).sum())
    return out
