"""Small original-format ISPD2005-like designs: a generated design whose macros are made fixed
terminals at their legal reference positions (inside the core), pads fixed outside it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from flow.bookshelf import write_design
from flow.generate import generate_design


def write_original(folder: Path, name: str = "adaptec1", cells: int = 1200, macros: int = 63, pads: int = 480,
                   seed: int = 5) -> Path:
    """Write the design to `folder`; its `.aux`. adaptec1's 63 macros and 480 pads by default."""
    d, ref = generate_design(cells=cells, macros=macros, pads=pads, seed=seed, name=name)
    m = d.macro_mask & d.movable
    p = d.placement.copy()
    p.x[m], p.y[m] = ref.x[m], ref.y[m]
    terminal = d.terminal | m
    p.fixed_flag = terminal.copy()
    orig = replace(d, terminal=terminal, placement=p, _kind=None)
    return write_design(orig, Path(folder), name)
