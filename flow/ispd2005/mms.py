"""ISPD2005 -> MMS conversion (Yan, Viswanathan, Chu, DAC 2009).

Rule (checked on adaptec1 against the real MMS file): a terminal lying entirely inside the core row
area is a macro and becomes movable; every other terminal is an I/O pad, kept fixed with its size
set to 0x0. Pin offsets of the shrunk pads are set to 0 (a 0x0 pad has its pins at its point).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from flow.bookshelf import write_design
from flow.bookshelf.text import atomic_write_text
from flow.bookshelf.writer import nodes_text, pl_text, scl_text
from flow.design import Design, Placement


def to_mms(design: Design) -> Design:
    """The MMS version of an ISPD2005 design."""
    d = design
    p = d.placement
    w, h = d.oriented_size()
    xl, yl, xh, yh = d.core
    inside = (p.x >= xl) & (p.y >= yl) & (p.x + w <= xh) & (p.y + h <= yh)
    macro = d.terminal & inside
    pad = d.terminal & ~inside
    width = np.where(pad, 0.0, d.width)
    height = np.where(pad, 0.0, d.height)
    on_pad = pad[d.pin_node]
    # a pad shrunk to a point keeps its pins at its centre
    cx = np.where(pad, p.x + w / 2, p.x)
    cy = np.where(pad, p.y + h / 2, p.y)
    placement = Placement(cx, cy, np.where(pad | macro, 0, p.orient).astype(np.int8), p.fixed_flag & ~macro)
    return replace(
        d,
        width=width,
        height=height,
        terminal=d.terminal & ~macro,
        terminal_ni=d.terminal_ni & ~macro,
        pin_dx=np.where(on_pad, 0.0, d.pin_dx),
        pin_dy=np.where(on_pad, 0.0, d.pin_dy),
        placement=placement,
        _kind=None,
        _index=None,
    )


def convert_mms(design: Design, out_dir: Path) -> list[Path]:
    """Write the MMS design; without a netlist (partial copies) only .nodes, .pl and .scl."""
    mms = to_mms(design)
    out_dir = Path(out_dir)
    if design.num_nets:
        aux = write_design(mms, out_dir)
        return [aux.with_suffix(s) for s in (".aux", ".nodes", ".nets", ".wts", ".pl", ".scl")]
    written = []
    for ext, text in (("nodes", nodes_text(mms)), ("pl", pl_text(mms)), ("scl", scl_text(mms))):
        path = out_dir / f"{design.name}.{ext}"
        atomic_write_text(path, text)
        written.append(path)
    return written
