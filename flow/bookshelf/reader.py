"""Bookshelf reader (.aux .nodes .nets .wts .pl .scl, plain or .gz): one dispatcher over two parsers.

:mod:`flow.bookshelf.fast` (bytes, no Python string per token) reads the common layouts;
:mod:`flow.bookshelf.reference` (``str.split``) reads every file the format allows and names the
line of an error. Both give identical arrays. Each file goes to the fast parser first; where it
raises :class:`Fallback` (a layout it does not know, or an input error: it reports none itself) the
reference parser reads the file, and a debug log line names the file and the reason. Nothing else
is caught: any other exception from the fast parser is a bug and surfaces as one.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from flow.bookshelf import fast, reference, scan
from flow.bookshelf.reference import read_aux, read_scl, read_wts
from flow.bookshelf.scan import Fallback, NameTable
from flow.design import Design, Placement
from flow.errors import BookshelfError

log = logging.getLogger(__name__)

__all__ = ["FAST", "Fallback", "read_aux", "read_design", "read_netlist", "read_nodes", "read_pl", "read_placement",
           "read_scl", "read_wts"]

FAST = True  # False: every file through the reference parser (the tests compare the two)
ISPD2005 = {"adaptec1", "adaptec2", "adaptec3", "adaptec4", "bigblue1", "bigblue2", "bigblue3", "bigblue4"}
T = TypeVar("T")


def either(path: Path, fast_read: Callable[[], T], reference_read: Callable[[], T]) -> T:
    """`fast_read()`, or `reference_read()` where the fast parser declines the file `path`."""
    if FAST:
        try:
            return fast_read()
        except Fallback as why:
            log.debug("%s: the fast Bookshelf parser declines (%s); the reference parser reads it", path,
                      str(why) or "no reason given")
    return reference_read()


def read_nodes(path: Path) -> tuple[np.ndarray, ...]:
    """(names, width, height, terminal, terminal_ni) from a `.nodes` file."""
    path = Path(path)
    return either(path, lambda: fast.read_nodes(path), lambda: reference.read_nodes(path))[:5]


def read_pl(path: Path, check_unique: bool = True) -> tuple[np.ndarray, ...]:
    """(names, x, y, orient, fixed) from a Bookshelf `.pl` (orientation and header optional)."""
    path = Path(path)
    return either(path, lambda: fast.read_pl(path, check_unique), lambda: reference.read_pl(path, check_unique))


def read_placement(path: Path, design: Design, require_all: bool = True) -> Placement:
    """A `.pl` mapped onto the design's nodes; with `require_all` every node must be listed."""
    return _placement(Path(path), design, require_all, None)


def _placement(path: Path, design: Design, require_all: bool, table: NameTable | None) -> Placement:
    """read_placement, the nodes' NameTable reused where the caller has it."""

    def fast_read() -> Placement:
        """The fast parser, with the nodes' NameTable (made here when the caller has none)."""
        names = table if table is not None else NameTable.from_names(design.node_names)
        return fast.read_placement(path, design, names, require_all)

    return either(path, fast_read, lambda: reference.read_placement(path, design, require_all))


# ----- whole design ----------------------------------------------------------------------------


def read_design(aux: str | Path, allow_missing: bool = False, netlist: bool = True) -> Design:
    """Read an `.aux` and every file it names.

    With `allow_missing`, a missing `.nets` gives an empty netlist and a missing `.pl` puts every
    node at the origin (ISPD2005 partial copies); otherwise a missing file is an error. Without
    `netlist`, the `.nets` and `.wts` are left for :func:`read_netlist` (the netlist is empty).
    """
    aux = Path(aux)
    files = read_aux(aux)
    for ext in ("nodes", "scl", "nets", "pl"):
        if ext != "nets" or netlist:
            _check_present(aux, files, ext, allow_missing)
    size = _total_size(files)
    with scan.page_size_for(size), scan.design_bytes(size):
        return _read_files(aux, files, netlist)


def read_netlist(aux: str | Path, design: Design, allow_missing: bool = False) -> Design:
    """`design` (read by read_design without its netlist) with the `.nets` and `.wts` its `.aux` names:
    then what read_design reads, without a second read of the `.nodes`, `.scl` and `.pl`."""
    aux = Path(aux)
    files = read_aux(aux)
    _check_present(aux, files, "nets", allow_missing)
    if files.get("nets") is not None:
        size = _total_size(files)
        with scan.page_size_for(size), scan.design_bytes(size):
            _read_netlist(design, files, None)
    return design


def _check_present(aux: Path, files: dict, ext: str, allow_missing: bool) -> None:
    """A BookshelfError when the `.ext` file the `.aux` names is missing (unless `allow_missing` and
    it is the `.nets` or `.pl`)."""
    if files.get(ext) is None and not (allow_missing and ext in ("nets", "pl")):
        raise BookshelfError(aux, f"the .{ext} file it names is missing: {files.get(ext + ':name')}"
                                  f"{_missing_hint(aux, ext)}", 1)


def _missing_hint(aux: Path, ext: str) -> str:
    """What to do about a missing file of a partial ISPD2005 copy (the shared copies come without .nets)."""
    if Path(aux).stem.lower() not in ISPD2005:
        return ""
    return (" (a partial ISPD2005 copy: `flow fetch ispd2005` downloads the whole benchmarks, or use the ICCAD04 "
            "designs at hand, e.g. `--designs ibm01,ibm02,ibm03,ibm04,ibm06` for `flow paper` / `flow table`)")


def _total_size(files: dict) -> int:
    """Bytes of the files an .aux names (those there)."""
    total = 0
    for key, path in files.items():
        if ":" not in key and path is not None:
            try:
                total += path.stat().st_size
            except OSError:
                pass  # reading it reports the error
    return total


def _read_files(aux: Path, files: dict, netlist: bool) -> Design:
    """read_design once the files are known to be there."""
    path = files["nodes"]
    # `lookup`: the fast parser's NameTable of the names, or the reference parser's pandas Index
    names, width, height, terminal, terminal_ni, lookup = either(
        path, lambda: fast.read_nodes(path), lambda: reference.read_nodes(path))
    table = lookup if isinstance(lookup, NameTable) else None
    if table is None and FAST:  # one NameTable for the fast reads of the .nets and the .pl
        try:
            table = NameTable.from_names(names)
        except Fallback:
            pass  # names it cannot hold: the fast reads below decline, and say so
    n = len(names)
    design = Design.without_nets(
        aux.stem, names, width, height, terminal, terminal_ni, read_scl(files["scl"]),
        Placement(np.zeros(n), np.zeros(n), np.zeros(n, np.int8), np.zeros(n, bool)),
        source={k: v for k, v in files.items() if v is not None and ":" not in k},
        _index=None if isinstance(lookup, NameTable) else lookup,  # a pandas Index only when a lookup needs one
    )
    if netlist and files.get("nets") is not None:
        _read_netlist(design, files, table)
    if files.get("pl") is not None:
        design.placement = _placement(files["pl"], design, True, table)
    return design


def _read_netlist(design: Design, files: dict, table: NameTable | None) -> None:
    """The `.nets` (and `.wts`) into `design`."""
    path = files["nets"]

    def fast_read() -> tuple[np.ndarray, ...]:
        """The fast parser, with the nodes' NameTable (made where the .nodes went to the reference parser)."""
        return fast.read_nets(path, table if table is not None else NameTable.from_names(design.node_names))

    nn, start, pnode, dx, dy, pdir = either(path, fast_read, lambda: reference.read_nets(path, design.node_index))
    design.net_names, design.net_start, design.pin_node = nn, start, pnode
    design.pin_dx, design.pin_dy, design.pin_dir = dx, dy, pdir
    design.net_weight = np.ones(len(nn))
    if files.get("wts") is not None:
        design.net_weight, node_w = read_wts(files["wts"], nn, design.node_index)
        if node_w is not None:
            design.node_weight = np.pad(node_w, (0, max(0, len(design.node_names) - len(node_w))))
