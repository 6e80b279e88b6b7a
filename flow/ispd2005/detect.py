"""Tell an original-format ISPD2005 design (its macros are fixed terminals inside the core) from its
MMS form and from every other design, reading only `.nodes`, `.scl` and `.pl` (no netlist)."""

from __future__ import annotations

from pathlib import Path

from flow.bookshelf.reader import read_aux, read_design
from flow.design import Design
from flow.ispd2005.mms import rule_macros


def read_geometry(aux: Path) -> Design | None:
    """The design as read_design reads it but without its netlist (the `.nets` and `.wts` are left for
    flow.bookshelf.reader.read_netlist); None without a `.pl`."""
    files = read_aux(Path(aux))
    if files.get("pl") is None or files.get("nodes") is None or files.get("scl") is None:
        return None
    return read_design(aux, allow_missing=True, netlist=False)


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
