"""Design statistics, as `flow info` prints them."""

from __future__ import annotations

import numpy as np

from flow.design import Design


def summary(design: Design) -> dict:
    """Counts, core box and utilization (movable area / free core area)."""
    d = design
    xl, yl, xh, yh = d.core
    area = d.width * d.height
    macro, pad, cell = d.macro_mask, d.pad_mask, d.cell_mask
    movable = d.movable
    core_area = (xh - xl) * (yh - yl)
    fixed_in_core = d.fixed & ~pad
    free = core_area - float(area[fixed_in_core].sum())
    return {
        "design": d.name,
        "nodes": int(d.num_nodes),
        "terminals": int(d.terminal.sum()),
        "macros": int(macro.sum()),
        "movable_macros": int((macro & movable).sum()),
        "fixed_macros": int((macro & ~movable).sum()),
        "pads": int(pad.sum()),
        "cells": int(cell.sum()),
        "nets": int(d.num_nets),
        "pins": int(d.num_pins),
        "rows": int(len(d.rows)),
        "row_height": d.rows.row_height,
        "core": [xl, yl, xh, yh],
        "utilization": float(area[movable].sum() / free) if free > 0 else float("nan"),
        "macro_area_fraction": float(area[macro].sum() / core_area) if core_area > 0 else float("nan"),
        "max_net_degree": int(np.max(d.net_degree)) if d.num_nets else 0,
    }
