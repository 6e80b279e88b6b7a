"""Tell an original-format ISPD2005 design (its macros are fixed terminals inside the core) from its
MMS form and from every other design, reading only `.nodes`, `.scl` and `.pl` (no netlist)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flow.bookshelf.reader import read_aux, read_nodes, read_placement, read_scl
from flow.design import Design, Placement
from flow.ispd2005.mms import rule_macros


def read_geometry(aux: Path) -> Design | None:
    """The design's nodes, rows and placement with an empty netlist; None without a `.pl`."""
    files = read_aux(Path(aux))
    if files.get("pl") is None or files.get("nodes") is None or files.get("scl") is None:
        return None
    names, width, height, terminal, terminal_ni = read_nodes(files["nodes"])  # type: ignore[arg-type]
    rows = read_scl(files["scl"])  # type: ignore[arg-type]
    n = len(names)
    empty = Placement(np.zeros(n), np.zeros(n), np.zeros(n, np.int8), np.zeros(n, bool))
    design = Design.without_nets(Path(aux).stem, names, width, height, terminal, terminal_ni, rows, empty)
    design.placement = read_placement(files["pl"], design)  # type: ignore[arg-type]
    return design


def original_ispd2005(design: Design) -> str | None:
    """Why `design` is an original-format ISPD2005 design (None when it is not): some terminals of
    nonzero area lie wholly inside the core rows (macros the MMS form makes movable) and no macro is
    movable (an MMS or mixed-size design has movable macros)."""
    d = design
    in_core = rule_macros(d) & (d.width * d.height > 0) & ~d.terminal_ni
    if not in_core.any() or (d.macro_mask & d.movable).any():
        return None
    pads = int((d.terminal & ~in_core).sum())
    return (f"{int(in_core.sum())} terminals of nonzero area lie wholly inside the core rows, {pads} others "
            f"outside, and no macro is movable")
