"""`pl:PATH`: take macro positions from another tool's placement file.

Two formats are told apart and the choice is stated in the result's info:
- Bookshelf `.pl`: lower-left corners, `UCLA pl 1.0` header and `: orient` optional;
- `name x y` CENTRES, as MaskPlace and WireMask-BBO write them (no header, no orientation).
A file with a header or an orientation column is Bookshelf. A bare 3-column file is read as centres
unless the lower-left reading puts every macro on a row boundary and the centre reading does not.
Pads stay where the design has them (`pads="fixed"`, the default) or take the file's positions
(`pads="as-given"`); macros the file does not list keep the design's position and are counted.
Whatever the file gives that is not taken (fixed macros, pads kept fixed, cells) and every movable
macro it misses is a warning the run prints; a file that places no macro at all is an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flow.bookshelf import read_pl
from flow.bookshelf.text import read_text, strip_comments
from flow.design import PAD, Design
from flow.errors import BookshelfError, FlowError
from flow.methods.base import MethodResult

COORDS = ("auto", "centre", "lower-left")
PAD_RULES = ("fixed", "as-given")
_ALIASES = {"center": "centre", "centre": "centre", "lower-left": "lower-left", "lowerleft": "lower-left",
            "ll": "lower-left", "auto": "auto", None: "auto"}


def _on_rows(design: Design, y: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Whether each lower-left y lies on a row boundary."""
    rows = np.sort(np.concatenate([design.rows.y, design.rows.y + design.rows.height]))
    pos = np.clip(np.searchsorted(rows, y), 1, len(rows) - 1)
    near = np.minimum(np.abs(rows[pos] - y), np.abs(rows[pos - 1] - y))
    return near <= tol * max(1.0, design.rows.row_height)


def detect_format(path: Path, design: Design, names, x, y, idx) -> tuple[str, str]:
    """(format, reason): format is "bookshelf" (lower-left) or "centre"."""
    toks = strip_comments(read_text(path)).split()
    if toks[:1] == ["UCLA"]:
        return "bookshelf", "has a 'UCLA pl' header"
    if ":" in toks:
        return "bookshelf", "has an orientation column"
    macros = (idx >= 0) & design.macro_mask[np.maximum(idx, 0)]
    if not macros.any():
        return "centre", "bare 'name x y' lines (no macro to test row alignment on)"
    mi = idx[macros]
    w, h = design.oriented_size()
    ll_rows = _on_rows(design, y[macros]).mean()
    c_rows = _on_rows(design, y[macros] - h[mi] / 2).mean()
    if ll_rows >= 0.999 and c_rows < 0.999:
        return "bookshelf", "bare 'name x y' lines whose y are all row boundaries as lower-left corners"
    return "centre", "bare 'name x y' lines (MaskPlace / WireMask-BBO centre convention)"


def import_pl(path: Path, design: Design, coords: str | None = "auto", pads: str = "fixed") -> tuple:
    """(placement, info) with the file's macro positions on the design's placement."""
    path = Path(path)
    coords = _ALIASES.get(coords, coords)
    if coords not in COORDS:
        raise FlowError(f"--coords must be one of centre, lower-left (got {coords!r})")
    if pads not in PAD_RULES:
        raise FlowError(f"--pads must be one of {', '.join(PAD_RULES)} (got {pads!r})")
    if path.is_dir():
        raise FlowError(f"{path}: a folder, not a placement file (pl:PATH names a .pl file)")
    if not path.is_file():
        raise FlowError(f"{path}: placement file not found")
    names, x, y, orient, _ = read_pl(path)
    if len(names) == 0:
        raise BookshelfError(path, "no placement lines")
    idx = design.node_index(names)
    if (idx < 0).any():
        bad = names[idx < 0]
        more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
        raise BookshelfError(path, f"{len(bad)} names not in design {design.name!r}: "
                                   f"{', '.join(map(str, bad[:5]))}{more}")
    fmt, reason = detect_format(path, design, names, x, y, idx)
    if coords != "auto":
        fmt, reason = ("centre" if coords == "centre" else "bookshelf"), f"forced by coords={coords}"
    has_orient = ":" in strip_comments(read_text(path)).split()
    p = design.placement.copy()
    o = orient if has_orient else p.orient[idx]
    w, h = design.oriented_size(p.orient.copy() if not has_orient else _scatter(p.orient, idx, o))
    llx, lly = x.astype(float), y.astype(float)
    if fmt == "centre":
        llx, lly = llx - w[idx] / 2, lly - h[idx] / 2
    kind = design.kind[idx]
    movable = design.movable[idx]
    take_macro = (kind == 1) & movable
    is_pad = kind == PAD
    moved = (np.abs(llx - p.x[idx]) > 1e-9) | (np.abs(lly - p.y[idx]) > 1e-9)
    take = take_macro | (is_pad & (pads == "as-given"))
    check_bounds(path, design, names[take], llx[take], lly[take])
    t = idx[take]
    p.x[t], p.y[t], p.orient[t] = llx[take], lly[take], o[take]
    want = design.macro_mask & design.movable
    listed = np.zeros(design.num_nodes, bool)
    listed[idx] = True
    missed = np.flatnonzero(want & ~listed)
    info = {
        "file": str(path),
        "format": "bookshelf (lower-left)" if fmt == "bookshelf" else "name x y (centre)",
        "format_reason": reason,
        "coords": "lower-left" if fmt == "bookshelf" else "centre",
        "pads_rule": pads,
        "lines": int(len(names)),
        "macros_placed": int(take_macro.sum()),
        "macros_missed": int(len(missed)),
        "macros_missed_names": [str(s) for s in design.node_names[missed[:20]]],
        "pads_listed": int(is_pad.sum()),
        "pads_moved_by_file": int((is_pad & moved).sum()),
        "pads_applied": int((is_pad & take).sum()),
        "fixed_macros_listed": int(((kind == 1) & ~movable).sum()),
        "fixed_macros_ignored": int(((kind == 1) & ~movable & moved).sum()),
        "cells_ignored": int((kind == 0).sum()),
    }
    return p, info


FAR = 1000.0  # a coordinate more than this many core spans from the core is not a placement


def check_bounds(path: Path, design: Design, names: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """A BookshelfError naming the node and its line when a position the method takes is not finite or
    lies more than FAR core spans from the core (``m0 -1e308 1e308``)."""
    from flow.bookshelf.text import line_of_token

    xl, yl, xh, yh = design.core
    span = max(xh - xl, yh - yl, 1.0)
    far = ~np.isfinite(x) | ~np.isfinite(y) | (np.abs(x - 0.5 * (xl + xh)) > FAR * span) | (
        np.abs(y - 0.5 * (yl + yh)) > FAR * span)
    if far.any():
        i = int(np.argmax(far))
        raise BookshelfError(path, f"node {names[i]} at ({x[i]:.6g}, {y[i]:.6g}) is more than {FAR:g} core spans "
                                   f"from the core ({xl:g} {yl:g} {xh:g} {yh:g}): not a placement",
                             line_of_token(path, str(names[i])))


def check_import(path: Path, design: Design, info: dict) -> list[str]:
    """The warnings for what the file gave but the method did not take; raises when it placed no macro."""
    d = design
    want = int((d.macro_mask & d.movable).sum())
    ignored, listed = info["fixed_macros_ignored"], info["fixed_macros_listed"]
    if info["macros_placed"] == 0 and (want or listed):
        hint = (f"; its {listed} macros are fixed in {d.name!r} (an original-format ISPD2005 design placed "
                f"--as-given? without --as-given the flow places its MMS form, where they move)" if listed else "")
        raise FlowError(f"{path}: placed no macro of {d.name!r} ({want} movable macros; the file lists "
                        f"{info['lines']} nodes){hint}")
    warns = []
    if ignored:
        warns.append(f"{ignored} macros in {path} are fixed in {d.name!r} and were ignored (they keep the design's "
                     f"positions)")
    if info["macros_missed"]:
        n = info["macros_missed"]
        more = f" and {n - 5} more" if n > 5 else ""
        warns.append(f"{n} movable macros are not in {path} and keep the design's positions: "
                     f"{', '.join(info['macros_missed_names'][:5])}{more}")
    if info["pads_moved_by_file"] and not info["pads_applied"]:
        warns.append(f"{info['pads_moved_by_file']} pads {path} puts elsewhere stay where the design has them "
                     f"(--pads as-given takes the file's)")
    if info["cells_ignored"]:
        warns.append(f"{info['cells_ignored']} std-cell lines in {path} ignored (the pl: method takes macros; "
                     f"the placer places the cells)")
    return warns


def _scatter(base: np.ndarray, idx: np.ndarray, vals: np.ndarray) -> np.ndarray:
    out = base.copy()
    out[idx] = vals
    return out


class FromPlMethod:
    """Macros (and with pads="as-given" pads) from a placement file."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.name = f"pl:{path}"
        self.input_files = [self.path]

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        coords = options.get("coords") or "auto"
        pads = options.get("pads") or "fixed"
        placement, info = import_pl(self.path, design, coords=coords, pads=pads)
        warnings = check_import(self.path, design, info)
        if warnings:
            info["warnings"] = warnings
        return MethodResult(placement, {"file": str(self.path), "coords": coords, "pads": pads}, info)
