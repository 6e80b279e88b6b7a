"""ISPD2005 -> MMS conversion (Yan, Viswanathan, Chu, DAC 2009).

Rule (checked on adaptec1 against the real MMS file): a terminal lying entirely inside the core row
area is a macro and becomes movable; every other terminal is an I/O pad, kept fixed with its size
set to 0x0. Pin offsets of the shrunk pads are set to 0 (a 0x0 pad has its pins at its point).

The rule is exact on adaptec1 but not on every design (adaptec2: 159 movable of 566 where the paper's
MMS has 127 macros and 439 pads), so `count_mismatch` compares the counts with the paper's
(`flow/data/paper_benchmark_stats.csv`), and the real MMS `.nodes` wins where a user has it
(`macros_from_mms_nodes`).
"""

from __future__ import annotations

import csv
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from flow.bookshelf import write_design
from flow.bookshelf.text import atomic_write_text
from flow.bookshelf.writer import nodes_text, pl_text, scl_text
from flow.design import Design, Placement
from flow.errors import BookshelfError

PAPER_STATS = "paper_benchmark_stats.csv"


def rule_macros(design: Design) -> np.ndarray:
    """The terminals the MMS rule makes movable: those wholly inside the core rows."""
    d = design
    p = d.placement
    w, h = d.oriented_size()
    xl, yl, xh, yh = d.core
    inside = (p.x >= xl) & (p.y >= yl) & (p.x + w <= xh) & (p.y + h <= yh)
    return d.terminal & inside


def macros_from_mms_nodes(design: Design, nodes: Path) -> np.ndarray:
    """The terminals a real MMS `.nodes` lists as movable nodes (it must name the same nodes)."""
    from flow.bookshelf.reader import read_nodes

    names, _, _, terminal, _ = read_nodes(Path(nodes))
    idx = design.node_index(names)
    if (idx < 0).any() or len(names) != design.num_nodes:
        bad = names[idx < 0][:3].tolist()
        raise BookshelfError(nodes, f"does not list the nodes of {design.name} ({len(names)} nodes against "
                                    f"{design.num_nodes}; e.g. unknown {bad})")
    movable = np.zeros(design.num_nodes, bool)
    movable[idx] = ~terminal
    return design.terminal & movable


def to_mms(design: Design, macro: np.ndarray | None = None) -> Design:
    """The MMS version of an ISPD2005 design; `macro` (default: the rule) are the terminals made movable."""
    d = design
    p = d.placement
    w, h = d.oriented_size()
    macro = rule_macros(d) if macro is None else (np.asarray(macro, bool) & d.terminal)
    pad = d.terminal & ~macro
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


def paper_counts(name: str) -> tuple[int, int] | None:
    """(macros, io_pads) of the paper's MMS design `name`, None for a design it does not list."""
    text = resources.files("flow").joinpath("data", PAPER_STATS).read_text()
    for row in csv.DictReader(text.splitlines()):
        if row["design"] == name:
            return int(row["macros"]), int(row["io_pads"])
    return None


def count_mismatch(name: str, macros: int, pads: int) -> str | None:
    """A warning when (macros, pads) differ from the paper's MMS `name`; None when equal or not listed."""
    paper = paper_counts(name)
    if paper is None or paper == (macros, pads):
        return None
    return (f"{name}: the MMS conversion makes {macros} terminals movable macros and keeps {pads} fixed pads, "
            f"but the paper's MMS {name} has {paper[0]} macros and {paper[1]} pads "
            f"(flow/data/{PAPER_STATS}); results are not comparable with the paper's: give the real MMS files where "
            f"you have them (--mms-dir DIR holding {name}.aux, or only {name}.nodes for the macro set)")


def convert_mms(design: Design, out_dir: Path, macro: np.ndarray | None = None) -> list[Path]:
    """Write the MMS design; without a netlist (partial copies) only .nodes, .pl and .scl."""
    mms = to_mms(design, macro)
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
