"""Bookshelf writer: a normalized design that every Bookshelf tool accepts, DREAMPlace's strict
parser included (a name on every net, `: dx dy` on every pin, plain decimals, `/FIXED` on every
fixed node, a net-weight `.wts`). Vectorised with numpy.strings; every file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flow.bookshelf.text import atomic_write_text, fmt_numbers, join_columns
from flow.design import DIRECTIONS, ORIENTATIONS, Design, Placement

_ORIENT = np.array(ORIENTATIONS, dtype=object)
_DIRS = np.array(DIRECTIONS, dtype=object)


def _lines(arr: np.ndarray) -> str:
    return "\n".join(arr.tolist()) + ("\n" if len(arr) else "")


def pl_text(design: Design, placement: Placement | None = None, fixed: np.ndarray | None = None) -> str:
    """A `.pl`: `name x y : orient [/FIXED]`, /FIXED on every fixed node (or on `fixed` if given)."""
    p = design.placement if placement is None else placement
    fixed = (design.terminal | p.fixed_flag) if fixed is None else fixed
    tag = np.where(fixed, np.where(design.terminal_ni, " /FIXED_NI", " /FIXED"), "").astype(object)
    body = join_columns(design.node_names, fmt_numbers(p.x), fmt_numbers(p.y), ":", _ORIENT[p.orient])
    body = np.strings.add(body, np.asarray(tag, dtype=body.dtype))
    return "UCLA pl 1.0\n\n" + _lines(body)


def write_pl(path: Path, design: Design, placement: Placement | None = None, fixed: np.ndarray | None = None) -> None:
    atomic_write_text(Path(path), pl_text(design, placement, fixed))


def nodes_text(design: Design) -> str:
    d = design
    tag = np.where(d.terminal, np.where(d.terminal_ni, "\tterminal_NI", "\tterminal"), "").astype(object)
    body = join_columns(d.node_names, fmt_numbers(d.width), fmt_numbers(d.height))
    body = np.strings.add(np.strings.add("\t", body), np.asarray(tag, dtype=body.dtype))
    head = f"UCLA nodes 1.0\n\nNumNodes : {d.num_nodes}\nNumTerminals : {int(d.terminal.sum())}\n"
    return head + _lines(body)


def nets_text(design: Design) -> str:
    d = design
    deg = d.net_degree
    total = d.num_nets + d.num_pins
    head_pos = d.net_start[:-1] + np.arange(d.num_nets)
    is_head = np.zeros(total, dtype=bool)
    is_head[head_pos] = True
    lines = np.empty(total, dtype=np.dtypes.StringDType())
    lines[head_pos] = join_columns("NetDegree :", deg.astype(str), d.net_names, sep=" ")
    pins = join_columns(
        d.node_names[d.pin_node], _DIRS[d.pin_dir], ":", fmt_numbers(d.pin_dx), fmt_numbers(d.pin_dy), sep=" "
    )
    lines[~is_head] = np.strings.add("\t", pins)
    return f"UCLA nets 1.0\n\nNumNets : {d.num_nets}\nNumPins : {d.num_pins}\n" + _lines(lines)


def wts_text(design: Design) -> str:
    """Net weights; only those different from 1 are listed (an empty file means all 1)."""
    d = design
    sel = d.net_weight != 1.0
    body = join_columns(d.net_names[sel], fmt_numbers(d.net_weight[sel]))
    return "UCLA wts 1.0\n\n" + _lines(body)


def scl_text(design: Design) -> str:
    r = design.rows
    parts = [f"UCLA scl 1.0\n\nNumRows : {len(r)}\n"]
    ys, hs, sw, ss, x0 = (fmt_numbers(a) for a in (r.y, r.height, r.site_width, r.site_spacing, r.x0))
    for i in range(len(r)):  # one block per row: thousands at most
        parts.append(
            "CoreRow Horizontal\n"
            f"  Coordinate   : {ys[i]}\n  Height       : {hs[i]}\n  Sitewidth    : {sw[i]}\n"
            f"  Sitespacing  : {ss[i]}\n  Siteorient   : {ORIENTATIONS[r.orient[i]]}\n"
            f"  Sitesymmetry : {r.symmetry[i]}\n  SubrowOrigin : {x0[i]}  NumSites : {int(r.num_sites[i])}\nEnd\n"
        )
    return "".join(parts)


def write_design(
    design: Design,
    out_dir: Path,
    name: str | None = None,
    placement: Placement | None = None,
    fixed: np.ndarray | None = None,
) -> Path:
    """Write a normalized design (.aux .nodes .nets .wts .pl .scl); returns the `.aux` path.

    `fixed` overrides which nodes are written /FIXED (e.g. macros fixed for DREAMPlace). The `.aux`
    is written last, so a design folder whose `.aux` exists is complete.
    """
    out_dir = Path(out_dir)
    name = name or design.name
    atomic_write_text(out_dir / f"{name}.nodes", nodes_text(design))
    atomic_write_text(out_dir / f"{name}.nets", nets_text(design))
    atomic_write_text(out_dir / f"{name}.wts", wts_text(design))
    atomic_write_text(out_dir / f"{name}.pl", pl_text(design, placement, fixed))
    atomic_write_text(out_dir / f"{name}.scl", scl_text(design))
    aux = out_dir / f"{name}.aux"
    files = " ".join(f"{name}.{e}" for e in ("nodes", "nets", "wts", "pl", "scl"))
    atomic_write_text(aux, f"RowBasedPlacement : {files}\n")
    return aux
