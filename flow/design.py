"""The in-memory design: flat numpy arrays, no Python object per node, pin or net.

Conventions (see ../shared/notes/placement-conventions.md):
- positions are LOWER-LEFT corners; pin offsets are relative to the node CENTRE, as for orientation N;
- nets are CSR: the pins of net ``i`` are ``net_start[i]:net_start[i+1]``;
- ``kind`` is CELL, MACRO or PAD (see :func:`classify`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

CELL, MACRO, PAD = 0, 1, 2
KIND_NAMES = ("cell", "macro", "pad")

ORIENTATIONS = ("N", "S", "E", "W", "FN", "FS", "FE", "FW")
ORIENT_CODE = {name: code for code, name in enumerate(ORIENTATIONS)}
DIRECTIONS = ("I", "O", "B")
DIR_CODE = {name: code for code, name in enumerate(DIRECTIONS)}


@dataclass
class Rows:
    """Placement rows (one entry per ``CoreRow``), all float64 except ``num_sites``."""

    y: np.ndarray
    height: np.ndarray
    site_width: np.ndarray
    site_spacing: np.ndarray
    x0: np.ndarray  # SubrowOrigin
    num_sites: np.ndarray  # int64
    orient: np.ndarray  # int8 codes into ORIENTATIONS (Siteorient; numeric "1" read as N)
    symmetry: np.ndarray  # object array of str, kept for writing

    def __len__(self) -> int:
        return len(self.y)

    @property
    def x1(self) -> np.ndarray:
        """Right end of each row."""
        return self.x0 + self.num_sites * self.site_spacing

    @property
    def row_height(self) -> float:
        """The most common row height."""
        vals, counts = np.unique(self.height, return_counts=True)
        return float(vals[np.argmax(counts)])


@dataclass
class Placement:
    """Lower-left positions and orientations of every node."""

    x: np.ndarray  # float64
    y: np.ndarray  # float64
    orient: np.ndarray  # int8
    fixed_flag: np.ndarray  # bool: /FIXED or /FIXED_NI written in the .pl

    def copy(self) -> Placement:
        return Placement(self.x.copy(), self.y.copy(), self.orient.copy(), self.fixed_flag.copy())


@dataclass
class Design:
    """A mixed-size placement problem read from (or written to) Bookshelf."""

    name: str
    node_names: np.ndarray  # object array of str
    width: np.ndarray  # float64
    height: np.ndarray  # float64
    terminal: np.ndarray  # bool: `terminal` or `terminal_NI` in .nodes
    terminal_ni: np.ndarray  # bool: `terminal_NI` in .nodes
    net_names: np.ndarray  # object array of str
    net_start: np.ndarray  # int64, len = nets + 1
    pin_node: np.ndarray  # int64
    pin_dx: np.ndarray  # float64, centre-relative, orientation N
    pin_dy: np.ndarray  # float64
    pin_dir: np.ndarray  # int8 codes into DIRECTIONS
    net_weight: np.ndarray  # float64, 1.0 unless a net-weight .wts says otherwise
    rows: Rows
    placement: Placement
    node_weight: np.ndarray | None = None  # a .wts holding node weights (ISPD02/ICCAD04)
    source: dict[str, Path] = field(default_factory=dict)
    _kind: np.ndarray | None = field(default=None, repr=False)
    _index: object = field(default=None, repr=False)

    @classmethod
    def without_nets(cls, name: str, node_names, width, height, terminal, terminal_ni, rows: Rows,
                     placement: Placement, **extra) -> Design:
        """A design with its nodes, rows and placement and an empty netlist (nets are added later)."""
        return cls(
            name=name,
            node_names=np.asarray(node_names, dtype=object),
            width=np.asarray(width, dtype=np.float64),
            height=np.asarray(height, dtype=np.float64),
            terminal=np.asarray(terminal, dtype=bool),
            terminal_ni=np.asarray(terminal_ni, dtype=bool),
            net_names=np.zeros(0, dtype=object),
            net_start=np.zeros(1, dtype=np.int64),
            pin_node=np.zeros(0, dtype=np.int64),
            pin_dx=np.zeros(0),
            pin_dy=np.zeros(0),
            pin_dir=np.zeros(0, dtype=np.int8),
            net_weight=np.zeros(0),
            rows=rows,
            placement=placement,
            **extra,
        )

    # ----- sizes -------------------------------------------------------------------------------
    @property
    def num_nodes(self) -> int:
        return len(self.node_names)

    @property
    def num_nets(self) -> int:
        return len(self.net_start) - 1

    @property
    def num_pins(self) -> int:
        return len(self.pin_node)

    @property
    def net_degree(self) -> np.ndarray:
        return np.diff(self.net_start)

    @property
    def pin_net(self) -> np.ndarray:
        """Net index of every pin."""
        return np.repeat(np.arange(self.num_nets, dtype=np.int64), self.net_degree)

    # ----- geometry ----------------------------------------------------------------------------
    @property
    def core(self) -> tuple[float, float, float, float]:
        """Core box (xl, yl, xh, yh): the bounding box of the rows."""
        r = self.rows
        return (float(r.x0.min()), float(r.y.min()), float(r.x1.max()), float((r.y + r.height).max()))

    @property
    def die(self) -> tuple[float, float, float, float]:
        """Bounding box of the core and every node at its placed position."""
        xl, yl, xh, yh = self.core
        w, h = self.oriented_size()
        p = self.placement
        return (
            min(xl, float(p.x.min())),
            min(yl, float(p.y.min())),
            max(xh, float((p.x + w).max())),
            max(yh, float((p.y + h).max())),
        )

    def oriented_size(self, orient: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Footprint (w, h) under the given orientations (E, W, FE, FW swap width and height)."""
        o = self.placement.orient if orient is None else orient
        swap = np.isin(o, [ORIENT_CODE[k] for k in ("E", "W", "FE", "FW")])
        return np.where(swap, self.height, self.width), np.where(swap, self.width, self.height)

    # ----- classification ----------------------------------------------------------------------
    @property
    def fixed(self) -> np.ndarray:
        """Fixed nodes: `terminal` in .nodes or /FIXED in .pl."""
        return self.terminal | self.placement.fixed_flag

    @property
    def kind(self) -> np.ndarray:
        if self._kind is None:
            self._kind = classify(self)
        return self._kind

    @property
    def macro_mask(self) -> np.ndarray:
        return self.kind == MACRO

    @property
    def pad_mask(self) -> np.ndarray:
        return self.kind == PAD

    @property
    def cell_mask(self) -> np.ndarray:
        return self.kind == CELL

    @property
    def movable(self) -> np.ndarray:
        return ~self.fixed

    def node_index(self, names) -> np.ndarray:
        """Indices of node names (-1 where unknown), through a pandas hash index."""
        import pandas as pd

        if self._index is None:
            self._index = pd.Index(self.node_names)
        return np.asarray(self._index.get_indexer(np.asarray(names, dtype=object)), dtype=np.int64)

    # ----- derived designs ---------------------------------------------------------------------
    def with_placement(self, placement: Placement) -> Design:
        """The same netlist with another placement (kinds are recomputed)."""
        return replace(self, placement=placement, _kind=None)

    def with_positions(self, x: np.ndarray, y: np.ndarray, orient: np.ndarray | None = None) -> Design:
        p = self.placement
        o = p.orient if orient is None else orient
        return self.with_placement(Placement(np.asarray(x, float), np.asarray(y, float), o, p.fixed_flag))


def classify(design: Design) -> np.ndarray:
    """Kind of each node.

    Pads: terminals (or /FIXED nodes) lying outside the core or of zero area, and `terminal_NI`
    nodes (they do not block). Macros: the other
    movable or fixed-in-core objects taller than a row. Std cells: the rest. A fixed object inside
    the core that is taller than a row (an ISPD2005 terminal macro) is a macro.
    """
    d = design
    w, h = d.oriented_size()
    x, y = d.placement.x, d.placement.y
    xl, yl, xh, yh = d.core
    inside = (x >= xl) & (y >= yl) & (x + w <= xh) & (y + h <= yh)
    zero_area = (d.width * d.height) <= 0
    fixed = d.terminal | d.placement.fixed_flag
    row_h = d.rows.row_height
    tall = d.height > row_h + 1e-9
    kind = np.full(d.num_nodes, CELL, dtype=np.int8)
    pad = (fixed & (~inside | zero_area)) | d.terminal_ni  # terminal_NI never blocks: a pin-like pad
    kind[tall & ~pad] = MACRO
    kind[pad] = PAD
    # a fixed non-tall object inside the core (rare) blocks like a macro
    kind[fixed & ~pad & ~tall] = MACRO
    return kind
