"""The reference Bookshelf parsers: each file split into str tokens once (``str.split``), the
structure recovered with numpy masks and cumulative sums, not a Python loop per line.

They read every file the format allows and, on a bad one, locate the error and name its line
(:class:`flow.errors.BookshelfError`). :mod:`flow.bookshelf.fast` gives identical arrays on the
common layouts; :mod:`flow.bookshelf.reader` chooses between the two.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flow.bookshelf.text import (
    EXTENSIONS,
    FIXED_TOKENS,
    TERMINAL_TOKENS,
    header,
    line_of_token,
    read_text,
    resolve_file,
    scatter_placement,
    strip_comments,
    to_float,
    to_int,
)
from flow.design import DIR_CODE, ORIENT_CODE, Design, Placement, Rows
from flow.errors import BookshelfError

if TYPE_CHECKING:
    import pandas as pd  # imported where used, not at start-up

log = logging.getLogger(__name__)
NodeIndex = Callable[[np.ndarray], np.ndarray]  # node names -> their indices (-1 where unknown)


def _tokens(path: Path, kind: str, keys: tuple[str, ...]) -> tuple[dict[str, int], np.ndarray, str]:
    """(header counts, the body tokens as an object array, the text without comments)."""
    text = strip_comments(read_text(path))
    toks = text.split()
    counts, start = header(path, toks, kind, keys)
    return counts, _objects(toks, start), text


def _objects(toks: list[str], start: int) -> np.ndarray:
    """An object array of the tokens from `start` (fromiter: no per-item type probing)."""
    return np.fromiter(toks[start:] if start else toks, dtype=object, count=len(toks) - start)


def _codes(values: np.ndarray, table: dict[str, int]) -> np.ndarray:
    """int8 codes of str tokens (-1 where unknown): one vectorised comparison per table entry."""
    out = np.full(len(values), -1, dtype=np.int8)
    for name, code in table.items():
        out[values == name] = code
    return out


def _nth_line(path: Path, pattern: str, n: int) -> int | None:
    """1-based line of the n-th (0-based) line matching the regex `pattern`."""
    rx = re.compile(pattern)
    k = -1
    for i, line in enumerate(read_text(path).splitlines(), 1):
        if rx.match(line.split("#", 1)[0]):
            k += 1
            if k == n:
                return i
    return None


# ----- .aux ------------------------------------------------------------------------------------


def read_aux(path: Path) -> dict[str, Path | None]:
    """The files an `.aux` names, by extension (None where the named file is missing)."""
    path = Path(path)
    text = strip_comments(read_text(path))
    if ":" not in text:
        raise BookshelfError(path, "expected 'RowBasedPlacement : <files>'", 1)
    names = text.split(":", 1)[1].split()
    files: dict[str, Path | None] = {}
    for name in names:
        ext = name[:-3] if name.endswith(".gz") else name
        ext = ext.rsplit(".", 1)[-1]
        if ext in EXTENSIONS:
            files[ext] = resolve_file(path.parent, name)
            files.setdefault(f"{ext}:name", path.parent / name)  # type: ignore[arg-type]
    for ext in ("nodes", "nets", "pl", "scl"):
        if ext not in files:
            raise BookshelfError(path, f"names no .{ext} file", 1)
    return files



# ----- .nodes ----------------------------------------------------------------------------------


def read_nodes(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, pd.Index]:
    """(names, width, height, terminal, terminal_ni, names' pandas Index) of a `.nodes` (the Index
    built once, reused for every name lookup)."""
    counts, body, text = _tokens(path, "nodes", ("NumNodes", "NumTerminals"))
    is_t = body == "terminal"
    is_ni = body == "terminal_NI"
    flag = is_t | is_ni
    rest = body[~flag]
    if len(rest) % 3 == 1:
        last = [ln for ln in text.splitlines() if ln.strip()][-1].split()
        if last == [rest[-1]]:
            log.warning("%s: last line %r has no size: skipped", path, rest[-1])
            rest = rest[:-1]
    flags = _terminal_flags(flag, is_ni, len(rest))
    if flags is None:
        _locate_nodes_error(path)
    terminal, terminal_ni = flags
    names = rest[0::3]
    size = to_float(path, rest[np.flatnonzero(np.arange(len(rest)) % 3)], "node size").reshape(-1, 2)
    width, height = size[:, 0].copy(), size[:, 1].copy()
    n = len(names)
    if "NumNodes" in counts and counts["NumNodes"] != n:
        raise BookshelfError(path, f"NumNodes says {counts['NumNodes']} but the file lists {n} nodes (truncated?)")
    if "NumTerminals" in counts and counts["NumTerminals"] != int(terminal.sum()):
        raise BookshelfError(
            path, f"NumTerminals says {counts['NumTerminals']} but the file marks {int(terminal.sum())} terminals"
        )
    if (width < 0).any() or (height < 0).any():
        bad = names[(width < 0) | (height < 0)][0]
        raise BookshelfError(path, f"node {bad} has a negative size", line_of_token(path, bad))
    flat = ~terminal & ((width == 0) | (height == 0))  # a pin or pad may have no area; a cell or macro may not
    if flat.any():
        bad = names[flat][0]
        raise BookshelfError(path, f"node {bad} is movable (not a terminal) but has zero width or height",
                             line_of_token(path, bad))
    index = _check_unique(path, names, "node")
    return names, width, height, terminal, terminal_ni, index


def _terminal_flags(flag: np.ndarray, is_ni: np.ndarray, n_rest: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(terminal, terminal_ni) per node from the `terminal` / `terminal_NI` token masks, given the
    `n_rest` other tokens (name, width, height per node); None when the layout is not that."""
    if n_rest % 3:
        return None
    pos = np.cumsum(~flag, dtype=np.int64)[flag]  # other tokens up to and including each flag's node
    if (pos % 3).any() or (pos == 0).any():  # a flag must follow a node's size
        return None
    terminal = np.zeros(n_rest // 3, dtype=bool)
    terminal_ni = np.zeros(n_rest // 3, dtype=bool)
    idx = pos // 3 - 1
    terminal[idx] = True
    terminal_ni[idx[is_ni[flag]]] = True
    return terminal, terminal_ni


def _check_unique(path: Path, names: np.ndarray, what: str) -> pd.Index:
    """The names' pandas Index (reused for lookups); a duplicate name is an error."""
    import pandas as pd

    index = pd.Index(names)
    if not index.is_unique:
        bad = names[index.duplicated()][0]
        raise BookshelfError(path, f"duplicate {what} name {bad!r}", line_of_token(path, bad))
    return index


def _locate_nodes_error(path: Path) -> None:
    """Raise the BookshelfError naming the first malformed node line of `path`."""
    text = read_text(path)
    seen_header = False
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].split()
        if not line or line[0] == "UCLA" or (len(line) >= 2 and line[1] == ":"):
            seen_header = True
            continue
        if not seen_header:
            continue
        if len(line) not in (3, 4) or (len(line) == 4 and line[3] not in TERMINAL_TOKENS):
            raise BookshelfError(path, f"expected 'name width height [terminal]', got {raw.strip()!r}", i)
    raise BookshelfError(path, "malformed node lines")


# ----- .nets -----------------------------------------------------------------------------------


def read_nets(path: Path, node_index: NodeIndex) -> tuple[np.ndarray, ...]:
    """(net_names, net_start, pin_node, pin_dx, pin_dy, pin_dir) from a `.nets` file.

    `node_index(names) -> indices` maps node names to indices (-1 if unknown).
    """
    counts, body, _ = _tokens(path, "nets", ("NumNets", "NumPins"))
    nd, degree = _net_heads(path, body)
    seg_end = np.append(nd[1:], len(body))
    pins = None
    if len(nd) and ((seg_end - nd) == 4 + 5 * degree).all():
        pins = _regular_nets(path, body, nd, degree)
    if pins is None:
        pins = _general_nets(path, body, nd, degree)
    return _finish_nets(path, counts, node_index, degree, *pins)


def _net_heads(path: Path, body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(token index of each net's `NetDegree`, its degree), each head checked."""
    nd = np.flatnonzero(body == "NetDegree")
    if len(body) and (len(nd) == 0 or nd[0] != 0):
        raise BookshelfError(path, f"expected 'NetDegree', got {body[0]!r}", line_of_token(path, body[0]))
    num_nets = len(nd)
    if num_nets and (nd[-1] + 2 >= len(body)):
        raise BookshelfError(
            path, f"net {num_nets - 1}: truncated NetDegree line", _nth_line(path, r"\s*NetDegree", num_nets - 1)
        )
    if num_nets and (body[nd + 1] != ":").any():
        k = int(np.flatnonzero(body[nd + 1] != ":")[0])
        raise BookshelfError(path, "expected 'NetDegree : <degree>'", _nth_line(path, r"\s*NetDegree", k))
    degree = to_int(path, body[nd + 2], "net degree") if num_nets else np.zeros(0, np.int64)
    return nd, degree


def _general_nets(path: Path, body: np.ndarray, nd: np.ndarray, degree: np.ndarray) -> tuple[np.ndarray, ...]:
    """(pin names, net names, pin_dir, pin_dx, pin_dy) of any layout: nets named or not, pins with
    offsets or not; a bad net or pin line is located and named."""
    num_nets = len(nd)
    seg_start = nd + 3
    seg_end = np.append(nd[1:], len(body))
    colon = body == ":"
    colon[nd + 1] = False
    ccum = np.concatenate([[0], np.cumsum(colon, dtype=np.int32)])
    extra = (seg_end - seg_start) - 2 * degree - 3 * (ccum[seg_end] - ccum[seg_start])
    if num_nets and ((extra < 0) | (extra > 1)).any():
        bad = int(np.flatnonzero((extra < 0) | (extra > 1))[0])
        nxt = "the end of the file" if bad == num_nets - 1 else "the next NetDegree"
        raise BookshelfError(
            path,
            f"net {bad}: NetDegree {degree[bad]} disagrees with the pin lines before {nxt} (truncated file?)",
            _nth_line(path, r"\s*NetDegree", bad),
        )
    has_name = extra == 1
    structural = np.zeros(len(body), dtype=bool)
    structural[nd] = structural[nd + 1] = structural[nd + 2] = True
    structural[seg_start[has_name]] = True
    cpos = np.flatnonzero(colon)
    structural[cpos] = True
    if len(cpos) and (cpos[-1] + 2 >= len(body)):
        raise BookshelfError(path, "truncated pin offset at the end of the file")
    structural[cpos + 1] = structural[cpos + 2] = True
    rest = body[~structural]
    pin_names = rest[0::2]
    pin_dir = _codes(rest[1::2], DIR_CODE)
    # an offset colon must follow a direction: an even number of rest tokens before it
    before = np.cumsum(~structural, dtype=np.int32)[cpos].astype(np.int64)
    if len(rest) != 2 * int(degree.sum()) or (before % 2).any() or (pin_dir < 0).any():
        _locate_pin_error(path)
    pin_dx = np.zeros(len(pin_names))
    pin_dy = np.zeros(len(pin_names))
    owner = before // 2 - 1
    pin_dx[owner] = to_float(path, body[cpos + 1], "pin offset")
    pin_dy[owner] = to_float(path, body[cpos + 2], "pin offset")
    net_names = np.empty(num_nets, dtype=object)
    net_names[has_name] = body[seg_start[has_name]]
    return pin_names, net_names, pin_dir, pin_dx, pin_dy


def _regular_nets(path: Path, body: np.ndarray, nd: np.ndarray, degree: np.ndarray) -> tuple[np.ndarray, ...] | None:
    """(pin names, net names, pin_dir, pin_dx, pin_dy) of the normalized layout (every net named,
    every pin `name dir : dx dy`): token positions follow from the degrees alone. None when the
    layout does not hold."""
    pin_net = np.repeat(np.arange(len(nd), dtype=np.int64), degree)
    start = np.concatenate([[0], np.cumsum(degree)])
    pos = nd[pin_net] + 4 + 5 * (np.arange(len(pin_net), dtype=np.int64) - start[pin_net])
    if len(pos) and not (body[pos + 2] == ":").all():
        return None
    pin_dir = _codes(body[pos + 1], DIR_CODE)
    if (pin_dir < 0).any():
        _locate_pin_error(path)
    both = to_float(path, body[(pos[:, None] + np.array([3, 4])).ravel()], "pin offset").reshape(-1, 2)
    return body[pos], body[nd + 3], pin_dir, both[:, 0], both[:, 1]


def _finish_nets(path: Path, counts: dict[str, int], node_index: NodeIndex, degree: np.ndarray,
                 pin_names: np.ndarray, net_names: np.ndarray, pin_dir: np.ndarray, pin_dx: np.ndarray,
                 pin_dy: np.ndarray) -> tuple[np.ndarray, ...]:
    """Map pin names to nodes, name unnamed nets, check the header counts."""
    num_nets = len(degree)
    net_start = np.concatenate([[0], np.cumsum(degree)]).astype(np.int64)
    pin_node = node_index(pin_names)
    if (pin_node < 0).any():
        p = int(np.flatnonzero(pin_node < 0)[0])
        net = int(np.searchsorted(net_start, p, side="right") - 1)
        raise BookshelfError(
            path, f"net {net}: unknown node {pin_names[p]!r}", _nth_line(path, rf"\s*{re.escape(pin_names[p])}\s", 0)
        )
    unnamed = np.flatnonzero(np.equal(net_names, None))
    if len(unnamed):
        net_names[unnamed] = np.char.add("n", unnamed.astype(str)).astype(object)
    if "NumNets" in counts and counts["NumNets"] != num_nets:
        raise BookshelfError(path, f"NumNets says {counts['NumNets']} but the file has {num_nets} nets (truncated?)")
    if "NumPins" in counts and counts["NumPins"] != len(pin_node):
        raise BookshelfError(
            path, f"NumPins says {counts['NumPins']} but the file has {len(pin_node)} pins (truncated?)"
        )
    return net_names, net_start, pin_node, pin_dx, pin_dy, pin_dir


def _locate_pin_error(path: Path) -> None:
    """Raise the BookshelfError naming the first malformed pin line of `path`."""
    for i, raw in enumerate(read_text(path).splitlines(), 1):
        line = raw.split("#", 1)[0].split()
        if (
            not line
            or line[0] in ("UCLA", "NetDegree")
            or (len(line) >= 2 and line[1] == ":" and line[0].startswith("Num"))
        ):
            continue
        ok = (len(line) == 2 or (len(line) == 5 and line[2] == ":")) and line[1] in DIR_CODE
        if not ok:
            raise BookshelfError(path, f"expected 'node I|O|B [: dx dy]', got {raw.strip()!r}", i)
    raise BookshelfError(path, "malformed pin lines")


# ----- .pl -------------------------------------------------------------------------------------


def read_pl(path: Path, check_unique: bool = True) -> tuple[np.ndarray, ...]:
    """(names, x, y, orient, fixed) from a Bookshelf `.pl` (orientation and header optional)."""
    text = strip_comments(read_text(path))
    toks = text.split()
    start = 3 if toks[:1] == ["UCLA"] else 0
    body = _objects(toks, start)
    colon = np.flatnonzero(body == ":")
    is_fixed = body == "/FIXED"
    is_fixed_ni = body == "/FIXED_NI"
    structural = is_fixed | is_fixed_ni
    structural[colon] = True
    if len(colon) and colon[-1] + 1 >= len(body):
        raise BookshelfError(path, "truncated last line (orientation missing after ':')")
    structural[colon + 1] = True
    rest = body[~structural]
    cs = np.cumsum(~structural, dtype=np.int32)
    before_colon = cs[colon].astype(np.int64)
    before_flag = cs[np.flatnonzero(is_fixed | is_fixed_ni)].astype(np.int64)
    if len(rest) % 3 or not _after_records(before_colon) or not _after_records(before_flag):
        _locate_pl_error(path)
    names = rest[0::3]
    xy = to_float(path, rest[np.flatnonzero(np.arange(len(rest)) % 3)], "position").reshape(-1, 2)
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    orient = np.zeros(len(names), dtype=np.int8)
    o = body[colon + 1]
    codes = _codes(o, ORIENT_CODE)
    if (codes < 0).any():
        bad = o[codes < 0][0]
        raise BookshelfError(path, f"unknown orientation {bad!r}", line_of_token(path, bad))
    orient[before_colon // 3 - 1] = codes
    fixed = np.zeros(len(names), dtype=bool)
    fixed[before_flag // 3 - 1] = True
    if check_unique:
        _check_unique(path, names, "node")
    return names, x, y, orient, fixed


def read_placement(path: Path, design: Design, require_all: bool = True) -> Placement:
    """A `.pl` mapped onto the design's nodes; with `require_all` every node must be listed."""
    names, x, y, orient, fixed = read_pl(path, check_unique=False)
    if len(names) == design.num_nodes and (names == design.node_names).all():
        idx = np.arange(len(names), dtype=np.int64)  # the usual case: same order as the .nodes
    else:
        idx = design.node_index(names)
    if (idx < 0).any():
        bad = names[idx < 0][0]
        raise BookshelfError(path, f"unknown node {bad!r}", line_of_token(path, bad))
    n = design.num_nodes
    if len(idx) and np.bincount(idx, minlength=n).max() > 1:
        bad = design.node_names[np.argmax(np.bincount(idx, minlength=n))]
        raise BookshelfError(path, f"node {bad!r} listed twice", line_of_token(path, bad))
    if require_all and len(idx) != n:
        missing = np.setdiff1d(np.arange(n), idx)
        raise BookshelfError(
            path,
            f"lists {len(idx)} of {n} nodes; node {design.node_names[missing[0]]!r} "
            f"(and {len(missing) - 1} more) missing",
        )
    return scatter_placement(design.placement, n, idx, (x, y, orient, fixed))


def _after_records(before: np.ndarray) -> bool:
    """Whether each of some tokens follows a whole record of 3 (`before`: the record tokens before each)."""
    return not ((before % 3).any() or (before == 0).any())


def _locate_pl_error(path: Path) -> None:
    """Raise the BookshelfError naming the first malformed placement line of `path`."""
    for i, raw in enumerate(read_text(path).splitlines(), 1):
        line = raw.split("#", 1)[0].split()
        if not line or line[0] == "UCLA":
            continue
        core = [t for t in line if t not in FIXED_TOKENS]
        flag_early = any(t in FIXED_TOKENS for t in line[:3])
        if len(core) not in (3, 5) or (len(core) == 5 and core[3] != ":") or flag_early:
            raise BookshelfError(path, f"expected 'name x y [: orient] [/FIXED]', got {raw.strip()!r}", i)
    raise BookshelfError(path, "malformed placement lines")


# ----- .scl ------------------------------------------------------------------------------------

_ROW_KEYS = {
    "coordinate": "y",
    "height": "height",
    "sitewidth": "site_width",
    "sitespacing": "site_spacing",
    "subroworigin": "x0",
    "numsites": "num_sites",
    "siteorient": "orient",
    "sitesymmetry": "symmetry",
}


def read_scl(path: Path) -> Rows:
    """Rows from a `.scl` file (a loop per row: rows number in the thousands, not millions)."""
    counts, body, _ = _tokens(path, "scl", ("NumRows",))
    starts = np.flatnonzero(body == "CoreRow")
    ends = np.flatnonzero(body == "End")
    if len(starts) != len(ends) or (len(starts) and (ends < starts).any()):
        raise BookshelfError(path, "unbalanced CoreRow / End (truncated file?)")
    vals: dict[str, list] = {v: [] for v in _ROW_KEYS.values()}
    for r, (s, e) in enumerate(zip(starts, ends, strict=True)):
        toks = list(body[s + 2 : e])
        row = {}
        i = 0
        while i < len(toks):
            key = toks[i].lower()
            if key in _ROW_KEYS and i + 2 < len(toks) and toks[i + 1] == ":":
                row[_ROW_KEYS[key]] = toks[i + 2]
                i += 3
            else:
                raise BookshelfError(path, f"row {r}: unexpected token {toks[i]!r}", _nth_line(path, r"\s*CoreRow", r))
        for need in ("y", "height", "x0", "num_sites"):
            if need not in row:
                raise BookshelfError(path, f"row {r}: missing {need}", _nth_line(path, r"\s*CoreRow", r))
        row.setdefault("site_width", "1")
        row.setdefault("site_spacing", row["site_width"])
        row.setdefault("orient", "N")
        row.setdefault("symmetry", "Y")
        for k, v in row.items():
            vals[k].append(v)
    if "NumRows" in counts and counts["NumRows"] != len(starts):
        raise BookshelfError(path, f"NumRows says {counts['NumRows']} but the file has {len(starts)} rows (truncated?)")
    arr = {k: np.array(v, dtype=object) for k, v in vals.items()}
    orient = np.array([ORIENT_CODE.get(o, 0) for o in arr["orient"]], dtype=np.int8)
    return Rows(
        y=to_float(path, arr["y"], "row coordinate"),
        height=to_float(path, arr["height"], "row height"),
        site_width=to_float(path, arr["site_width"], "site width"),
        site_spacing=to_float(path, arr["site_spacing"], "site spacing"),
        x0=to_float(path, arr["x0"], "subrow origin"),
        num_sites=to_int(path, arr["num_sites"], "number of sites"),
        orient=orient,
        symmetry=arr["symmetry"],
    )


# ----- .wts ------------------------------------------------------------------------------------


def read_wts(path: Path, net_names: np.ndarray, node_index: NodeIndex) -> tuple[np.ndarray, np.ndarray | None]:
    """(net_weight, node_weight or None): a `.wts` names either nets or nodes (ISPD02/ICCAD04)."""
    import pandas as pd

    text = strip_comments(read_text(path))
    toks = text.split()
    if toks[:1] != ["UCLA"]:
        raise BookshelfError(path, "not a Bookshelf .wts file (expected 'UCLA wts 1.0')", 1)
    body = np.array(toks[3:], dtype=object)
    net_weight = np.ones(len(net_names))
    if len(body) == 0:
        return net_weight, None
    if len(body) % 2:
        raise BookshelfError(path, "expected 'name weight' pairs (odd number of fields)")
    names, w = body[0::2], to_float(path, body[1::2], "weight")
    net_idx = pd.Index(net_names).get_indexer(names)
    if (net_idx >= 0).all():
        net_weight[net_idx] = w
        return net_weight, None
    node_idx = node_index(names)
    if (node_idx >= 0).all():
        n = int(node_idx.max()) + 1 if len(node_idx) else 0
        node_weight = np.zeros(max(n, 0))
        node_weight[node_idx] = w
        return net_weight, node_weight
    bad = names[(net_idx < 0) & (node_idx < 0)][0]
    raise BookshelfError(path, f"weight for unknown net or node {bad!r}", line_of_token(path, bad))

