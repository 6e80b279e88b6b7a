"""Vectorised Bookshelf reader (.aux .nodes .nets .wts .pl .scl, plain or .gz).

Two paths give identical arrays. The fast path (``_fast_*``, on :mod:`flow.bookshelf.scan`) never
makes a Python string per token: tokens are byte offsets, numbers are parsed from digit bytes,
names are matched as 8-byte words (in large designs by compiled loops, flow.bookshelf.kernels).
The reference path splits each file into str tokens once (``str.split``); the structure is then
recovered with numpy masks and cumulative sums, not a Python loop per line. The fast path declines
(``Fallback``) on anything unusual, errors included; the reference path then reads the file and
locates the error, so a bad file still names its line.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from flow.bookshelf import scan
from flow.bookshelf.scan import Fallback, NameTable, Tokens
from flow.bookshelf.text import header, line_of_token, read_text, resolve_file, strip_comments, to_float, to_int
from flow.design import DIR_CODE, ORIENT_CODE, Design, Placement, Rows
from flow.errors import BookshelfError

log = logging.getLogger(__name__)

TERMINAL_TOKENS = ("terminal", "terminal_NI")
FIXED_TOKENS = ("/FIXED", "/FIXED_NI")
EXTENSIONS = ("nodes", "nets", "wts", "pl", "scl")


def _tokens(path: Path, kind: str, keys: tuple[str, ...]) -> tuple[dict[str, int], np.ndarray, str]:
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


def read_nodes(path: Path):
    """(names, width, height, terminal, terminal_ni) from a `.nodes` file."""
    if FAST:
        try:
            return _fast_nodes(Path(path))[:5]
        except _DECLINED:
            pass
    return _read_nodes(path)[:5]


def _read_nodes(path: Path):
    """read_nodes plus the names' pandas Index (built once, reused for every name lookup)."""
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


def _terminal_flags(flag: np.ndarray, is_ni: np.ndarray, n_rest: int):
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


def _check_unique(path: Path, names: np.ndarray, what: str):
    """The names' pandas Index (reused for lookups); a duplicate name is an error."""
    import pandas as pd

    index = pd.Index(names)
    if not index.is_unique:
        bad = names[index.duplicated()][0]
        raise BookshelfError(path, f"duplicate {what} name {bad!r}", line_of_token(path, bad))
    return index


def _locate_nodes_error(path: Path) -> None:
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


def read_nets(path: Path, node_index):
    """(net_names, net_start, pin_node, pin_dx, pin_dy, pin_dir) from a `.nets` file.

    `node_index(names) -> indices` maps node names to indices (-1 if unknown).
    """
    counts, body, _ = _tokens(path, "nets", ("NumNets", "NumPins"))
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
    seg_start = nd + 3
    seg_end = np.append(nd[1:], len(body))
    if num_nets and ((seg_end - nd) == 4 + 5 * degree).all():
        fast = _regular_nets(path, body, nd, degree)
        if fast is not None:
            pin_names, net_names, pin_dir, pin_dx, pin_dy = fast
            return _finish_nets(path, counts, node_index, degree, pin_names, net_names, pin_dir, pin_dx, pin_dy)
    colon = body == ":"
    colon[nd + 1] = False
    ccum = np.concatenate([[0], np.cumsum(colon, dtype=np.int32)])
    k = ccum[seg_end] - ccum[seg_start]
    extra = (seg_end - seg_start) - 2 * degree - 3 * k
    if num_nets and ((extra < 0) | (extra > 1)).any():
        bad = int(np.flatnonzero((extra < 0) | (extra > 1))[0])
        line = _nth_line(path, r"\s*NetDegree", bad)
        nxt = "the end of the file" if bad == num_nets - 1 else "the next NetDegree"
        raise BookshelfError(
            path,
            f"net {bad}: NetDegree {degree[bad]} disagrees with the pin lines before {nxt} (truncated file?)",
            line,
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
    names_dirs_ok = len(rest) == 2 * int(degree.sum())
    pin_names = rest[0::2]
    pin_dir = _codes(rest[1::2], DIR_CODE)
    # an offset colon must follow a direction: an even number of rest tokens before it
    before = np.cumsum(~structural, dtype=np.int32)[cpos].astype(np.int64)
    if not names_dirs_ok or (before % 2).any() or (pin_dir < 0).any():
        _locate_pin_error(path)
    pin_dx = np.zeros(len(pin_names))
    pin_dy = np.zeros(len(pin_names))
    owner = before // 2 - 1
    pin_dx[owner] = to_float(path, body[cpos + 1], "pin offset")
    pin_dy[owner] = to_float(path, body[cpos + 2], "pin offset")
    net_names = np.empty(num_nets, dtype=object)
    net_names[has_name] = body[seg_start[has_name]]
    return _finish_nets(path, counts, node_index, degree, pin_names, net_names, pin_dir, pin_dx, pin_dy)


def _regular_nets(path: Path, body: np.ndarray, nd: np.ndarray, degree: np.ndarray):
    """Fast path for the normalized layout (every net named, every pin `name dir : dx dy`):
    token positions follow from the degrees alone. None when the layout does not hold."""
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


def _finish_nets(path, counts, node_index, degree, pin_names, net_names, pin_dir, pin_dx, pin_dy):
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


def read_pl(path: Path, check_unique: bool = True):
    """(names, x, y, orient, fixed) from a Bookshelf `.pl` (orientation and header optional)."""
    if FAST:
        try:
            tok, name_s, name_len, x, y, orient, fixed = _fast_pl(Path(path))
            if check_unique:
                NameTable.from_spans(tok, name_s, name_len)  # Fallback on a duplicate name
            return tok.strings_at(name_s, name_len), x, y, orient, fixed
        except _DECLINED:
            pass
    return _read_pl_ref(path, check_unique)


def _read_pl_ref(path: Path, check_unique: bool = True):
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
    if len(rest) % 3:
        _locate_pl_error(path)
    before_colon = np.cumsum(~structural, dtype=np.int32)[colon].astype(np.int64)
    if (before_colon % 3).any():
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
    fpos = np.flatnonzero(is_fixed | is_fixed_ni)
    fixed[np.cumsum(~structural, dtype=np.int32)[fpos].astype(np.int64) // 3 - 1] = True
    if check_unique:
        _check_unique(path, names, "node")
    return names, x, y, orient, fixed


def _locate_pl_error(path: Path) -> None:
    for i, raw in enumerate(read_text(path).splitlines(), 1):
        line = raw.split("#", 1)[0].split()
        if not line or line[0] == "UCLA":
            continue
        core = [t for t in line if t not in ("/FIXED", "/FIXED_NI")]
        if len(core) not in (3, 5) or (len(core) == 5 and core[3] != ":"):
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


def read_wts(path: Path, net_names: np.ndarray, node_index) -> tuple[np.ndarray, np.ndarray | None]:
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


# ----- whole design ----------------------------------------------------------------------------


def read_design(aux: str | Path, allow_missing: bool = False) -> Design:
    """Read an `.aux` and every file it names.

    With `allow_missing`, a missing `.nets` gives an empty netlist and a missing `.pl` puts every
    node at the origin (ISPD2005 partial copies); otherwise a missing file is an error.
    """
    aux = Path(aux)
    files = read_aux(aux)
    for ext in ("nodes", "scl", "nets", "pl"):
        if files.get(ext) is None and not (allow_missing and ext in ("nets", "pl")):
            raise BookshelfError(aux, f"the .{ext} file it names is missing: {files.get(ext + ':name')}"
                                      f"{_missing_hint(aux, ext)}", 1)
    size = _total_size(files)
    with scan.page_size_for(size), scan.design_bytes(size):
        return _read_files(aux, files)


ISPD2005 = {"adaptec1", "adaptec2", "adaptec3", "adaptec4", "bigblue1", "bigblue2", "bigblue3", "bigblue4"}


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


def _read_files(aux: Path, files: dict) -> Design:
    """read_design once the files are known to be there."""
    table = None
    if FAST:
        try:
            names, width, height, terminal, terminal_ni, table = _fast_nodes(files["nodes"])  # type: ignore[arg-type]
            node_index = None  # a pandas Index only when some lookup needs one (Design.node_index)
        except _DECLINED:
            pass
    if table is None:
        names, width, height, terminal, terminal_ni, node_index = _read_nodes(files["nodes"])  # type: ignore[arg-type]
    rows = read_scl(files["scl"])  # type: ignore[arg-type]
    n = len(names)
    design = Design.without_nets(
        aux.stem, names, width, height, terminal, terminal_ni, rows,
        Placement(np.zeros(n), np.zeros(n), np.zeros(n, np.int8), np.zeros(n, bool)),
        source={k: v for k, v in files.items() if v is not None and ":" not in k},
        _index=node_index,
    )
    if files.get("nets") is not None:
        nets = None
        if FAST:
            try:
                table = table if table is not None else NameTable.from_names(names)
                nets = _fast_nets(files["nets"], table)  # type: ignore[arg-type]
            except _DECLINED:
                pass
        if nets is None:
            nets = read_nets(files["nets"], design.node_index)  # type: ignore[arg-type]
        nn, start, pnode, dx, dy, pdir = nets
        design.net_names, design.net_start, design.pin_node = nn, start, pnode
        design.pin_dx, design.pin_dy, design.pin_dir = dx, dy, pdir
        design.net_weight = np.ones(len(nn))
        if files.get("wts") is not None:
            design.net_weight, node_w = read_wts(files["wts"], nn, design.node_index)  # type: ignore[arg-type]
            if node_w is not None:
                design.node_weight = np.pad(node_w, (0, max(0, n - len(node_w))))
    if files.get("pl") is not None:
        design.placement = _read_placement(files["pl"], design, True, table)  # type: ignore[arg-type]
    return design


def read_placement(path: Path, design: Design, require_all: bool = True) -> Placement:
    """A `.pl` mapped onto the design's nodes; with `require_all` every node must be listed."""
    return _read_placement(Path(path), design, require_all, None)


def _read_placement(path: Path, design: Design, require_all: bool, table: NameTable | None) -> Placement:
    if FAST:
        try:
            table = table if table is not None else NameTable.from_names(design.node_names)
            return _fast_placement(path, design, table, require_all)
        except _DECLINED:
            pass
    names, x, y, orient, fixed = _read_pl_ref(path, check_unique=False)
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
    p = design.placement
    if require_all and len(idx) != n:
        missing = np.setdiff1d(np.arange(n), idx)
        raise BookshelfError(
            path,
            f"lists {len(idx)} of {n} nodes; node {design.node_names[missing[0]]!r} "
            f"(and {len(missing) - 1} more) missing",
        )
    px = p.x.copy() if len(p.x) == n else np.zeros(n)
    py = p.y.copy() if len(p.y) == n else np.zeros(n)
    po = p.orient.copy() if len(p.orient) == n else np.zeros(n, np.int8)
    pf = p.fixed_flag.copy() if len(p.fixed_flag) == n else np.zeros(n, bool)
    px[idx], py[idx], po[idx], pf[idx] = x, y, orient, fixed
    return Placement(px, py, po, pf)


# ----- fast path (flow.bookshelf.scan): identical arrays, Fallback on anything unusual ---------

FAST = True  # False: every file through the reference path (the tests compare the two)
# what makes a file go through the reference path: the fast path's own refusal, or an input shape
# it trips on unforeseen (the reference path then reads the file and reports what is wrong)
_DECLINED = (Fallback, IndexError, KeyError, TypeError, ValueError, ArithmeticError)


def _fast_header(path: Path, tok: Tokens, kind: str, keys: tuple[str, ...]) -> tuple[dict[str, int], int]:
    head = tok.head(64)
    try:
        counts, start = header(path, head, kind, keys)
    except BookshelfError:
        raise Fallback from None
    if len(head) < len(tok) and start + 6 > len(head):
        raise Fallback  # a header longer than the tokens looked at
    return counts, start


def _fast_int_at(tok: Tokens, s: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Non-negative integers (as written by to_int's checks); Fallback otherwise."""
    f = tok.floats_at(s, length)
    if (f != np.round(f)).any() or (f < 0).any():
        raise Fallback
    return f.astype(np.int64)


def _fast_nodes(path: Path):
    """_read_nodes on the scanner; the last item is a NameTable instead of a pandas Index."""
    tok = Tokens.read(path, TERMINAL_TOKENS)
    counts, start = _fast_header(path, tok, "nodes", ("NumNodes", "NumTerminals"))
    flag_tok, is_ni = _flag_tokens(tok, start, TERMINAL_TOKENS)
    n_rest = len(tok) - start - len(flag_tok)
    if n_rest % 3 == 1:
        last = len(tok) - 1
        gap = tok.text(int(tok.end[last - 1]), int(tok.start[last]))
        alone = b"\n" in gap or b"\r" in gap  # the last token alone on the last non-empty line
        if (len(flag_tok) == 0 or flag_tok[-1] != last) and alone:
            log.warning("%s: last line %r has no size: skipped", path, tok.head(last + 1)[-1])
            n_rest -= 1
    owner = _flag_owners(flag_tok - start, n_rest, 3)
    if owner is None:
        raise Fallback
    n = n_rest // 3
    terminal = np.zeros(n, dtype=bool)
    terminal_ni = np.zeros(n, dtype=bool)
    terminal[owner] = True
    terminal_ni[owner[is_ni]] = True
    name_s, name_len, size = _records(tok, _record_tokens(start, n, 3, owner), 3, (1, 2))
    width, height = size[:, 0].copy(), size[:, 1].copy()
    if "NumNodes" in counts and counts["NumNodes"] != n:
        raise Fallback
    if "NumTerminals" in counts and counts["NumTerminals"] != int(terminal.sum()):
        raise Fallback
    if (width < 0).any() or (height < 0).any() or (~terminal & ((width == 0) | (height == 0))).any():
        raise Fallback  # the reference parser names the node and its line
    table = NameTable.from_spans(tok, name_s, name_len)  # Fallback on a duplicate name
    return table.strings(tok, name_s, name_len), width, height, terminal, terminal_ni, table


def _flag_tokens(tok: Tokens, lo: int, words: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the tokens from `lo` on equal to either word, sorted; whether each is the second)."""
    one, two = tok.find(words[0], lo), tok.find(words[1], lo)
    both = np.concatenate([one, two])
    order = np.argsort(both, kind="stable")
    return both[order], order >= len(one)


def _flag_owners(rel: np.ndarray, n_rest: int, per: int) -> np.ndarray | None:
    """The record owning each flag token (`rel`: its index in the body) when the other `n_rest`
    body tokens are records of `per` tokens and each flag follows a whole record; None otherwise."""
    if n_rest % per:
        return None
    pos = rel - np.arange(len(rel))  # other tokens up to and including each flag's record
    if (pos % per).any() or (pos == 0).any():
        return None
    return pos // per - 1


def _record_tokens(start: int, n: int, per: int, owner: np.ndarray) -> np.ndarray:
    """First token of each of n records of `per` tokens from `start`, the flags after each record
    (`owner`: the record of each flag, sorted) skipped."""
    first = np.arange(n, dtype=np.int64)
    first *= per
    first += start
    if len(owner):  # every flag shifts the records after its own by one token
        first += np.repeat(np.arange(len(owner) + 1), np.diff(np.concatenate([[0], owner + 1, [n]])))
    return first


def _records(tok: Tokens, first: np.ndarray, per: int, numeric: tuple[int, ...]):
    """(name start, name length, numbers) of the records of `per` tokens starting at `first`: the
    name is the first token, `numbers` (n, len(numeric)) the floats of the tokens `numeric`."""
    n = len(first)
    name_s = np.empty(n, dtype=tok.edges.dtype)
    name_len = np.empty(n, dtype=tok.edges.dtype)
    num = np.empty((n, len(numeric)))
    cols = list(numeric)
    if tok.jit is not None:
        got = tok.jit.records(tok.buf, tok.edges, first, per, np.array(cols, dtype=np.int64), name_s, name_len, num)
        if got == tok.jit.FALLBACK:
            raise Fallback
        if got == tok.jit.OK:
            return name_s, name_len, num
    for a in range(0, n, scan._BATCH):
        s, length = tok.spans(first[a : a + scan._BATCH], per)
        b = a + len(s)
        name_s[a:b], name_len[a:b] = s[:, 0], length[:, 0]
        num[a:b] = tok.floats_at(s[:, cols].ravel(), length[:, cols].ravel()).reshape(-1, len(cols))
    return name_s, name_len, num


def _fast_nets(path: Path, table: NameTable):
    """read_nets on the scanner, pin names matched against `table`."""
    tok = Tokens.read(path, ("NetDegree",))
    counts, start = _fast_header(path, tok, "nets", ("NumNets", "NumPins"))
    nb = len(tok) - start
    nd_abs = tok.find("NetDegree", start)
    nd = nd_abs - start
    if nb and (len(nd) == 0 or nd[0] != 0):
        raise Fallback
    num_nets = len(nd)
    if num_nets and (nd[-1] + 2 >= nb):
        raise Fallback
    degree, name_texts = _net_heads(tok, nd_abs, num_nets > 0 and nd[-1] + 3 < nb)
    seg_start = nd + 3
    seg_end = np.append(nd[1:], nb)
    if num_nets and ((seg_end - nd) == 4 + 5 * degree).all():
        pins = _regular_pins(tok, _PinTokens(nd_abs, degree), table)
        if pins is not None:
            return _fast_finish(counts, degree, scan.names_from_text(name_texts, num_nets), *pins)
    colon = tok.equals(":")[start:]
    colon[nd + 1] = False
    ccum = np.concatenate([[0], np.cumsum(colon, dtype=np.int32)])
    k = ccum[seg_end] - ccum[seg_start]
    extra = (seg_end - seg_start) - 2 * degree - 3 * k
    if num_nets and ((extra < 0) | (extra > 1)).any():
        raise Fallback
    has_name = extra == 1
    structural = np.zeros(nb, dtype=bool)
    structural[nd] = structural[nd + 1] = structural[nd + 2] = True
    structural[seg_start[has_name]] = True
    cpos = np.flatnonzero(colon)
    structural[cpos] = True
    if len(cpos) and (cpos[-1] + 2 >= nb):
        raise Fallback
    structural[cpos + 1] = structural[cpos + 2] = True
    rest = np.flatnonzero(~structural) + start
    if len(rest) != 2 * int(degree.sum()):
        raise Fallback
    pin_tok = rest[0::2]
    pin_dir = tok.codes(rest[1::2], DIR_CODE)
    before = np.cumsum(~structural, dtype=np.int32)[cpos].astype(np.int64)
    if (before % 2).any() or (pin_dir < 0).any():
        raise Fallback
    pin_dx = np.zeros(len(pin_tok))
    pin_dy = np.zeros(len(pin_tok))
    owner = before // 2 - 1
    pin_dx[owner] = tok.floats(cpos + 1 + start)
    pin_dy[owner] = tok.floats(cpos + 2 + start)
    net_names = np.empty(num_nets, dtype=object)
    net_names[has_name] = tok.strings(seg_start[has_name] + start)
    pin_node = table.lookup(tok, pin_tok)
    return _fast_finish(counts, degree, net_names, pin_node, pin_dir, pin_dx, pin_dy)


def _net_heads(tok: Tokens, nd: np.ndarray, named: bool):
    """(degree, name texts) of the nets whose `NetDegree` tokens are `nd`: each must be followed
    by ':' and a degree (Fallback otherwise); the texts (see scan.names_from_text) hold the token
    after them when `named`."""
    n = len(nd)
    degree = np.empty(n, dtype=np.int64)
    if tok.jit is not None:
        out = np.empty(tok.size + n + 1 if named else 1, dtype=np.uint8)  # only the pages written are touched
        got, m = tok.jit.net_heads(tok.buf, tok.edges, nd, int(named), degree, out)
        if got == tok.jit.FALLBACK:
            raise Fallback
        if got == tok.jit.OK:
            return degree, [out[:m]] if named else []
    texts = []
    k = 4 if named else 3
    for a in range(0, n, scan._BATCH):
        s, length = tok.spans(nd[a : a + scan._BATCH], k)
        if not tok.equals_at(":", s[:, 1], length[:, 1]).all():
            raise Fallback
        degree[a : a + len(s)] = _fast_int_at(tok, s[:, 2], length[:, 2])
        if named:
            texts.append(tok.name_text(s[:, 3], length[:, 3]))
    return degree, texts


class _PinTokens:
    """Token index of each pin's name when every net is `NetDegree : d name` and d pin lines of
    five tokens (`nd`: the NetDegree token of each net), made for one range of pins at a time."""

    def __init__(self, nd: np.ndarray, degree: np.ndarray):
        self.nd, self.degree = nd, degree
        self.first = np.cumsum(degree) - degree  # first pin of each net
        self.total = int(degree.sum())

    def __getitem__(self, part: slice) -> np.ndarray:
        a, b = part.start, min(part.stop, self.total)
        k0 = int(np.searchsorted(self.first, a, side="right")) - 1  # the nets holding pins a..b-1
        k1 = int(np.searchsorted(self.first, b - 1, side="right"))
        base = self.nd[k0:k1] + 4 - 5 * self.first[k0:k1]  # name token of pin i: base of its net + 5 i
        pos = np.repeat(base, self.degree[k0:k1])[a - self.first[k0] : b - self.first[k0]]
        pos += 5 * np.arange(a, b, dtype=np.int64)
        return pos


def _regular_pins(tok: Tokens, pins: _PinTokens, table: NameTable):
    """(pin_node, pin_dir, pin_dx, pin_dy) of pins `name dir : dx dy` whose name tokens are `pins`,
    one cache-sized batch at a time; None when some pin has no ':' there (not this layout)."""
    if tok.jit is not None:
        got = _regular_pins_jit(tok, pins, table)
        if got is not _DECLINE_JIT:
            return got
    n = pins.total
    node = np.empty(n, dtype=np.int64)
    pdir = np.empty(n, dtype=np.int8)
    dx, dy = np.empty(n), np.empty(n)
    for a in range(0, n, scan._BATCH):
        s, length = tok.spans(pins[a : a + scan._BATCH], 5)
        if not tok.equals_at(":", s[:, 2], length[:, 2]).all():
            return None
        b = a + len(s)
        pdir[a:b] = tok.codes_at(s[:, 1], length[:, 1], DIR_CODE)
        both = tok.floats_at(s[:, 3:].ravel(), length[:, 3:].ravel()).reshape(-1, 2)
        dx[a:b], dy[a:b] = both[:, 0], both[:, 1]
        node[a:b] = table.lookup_at(tok, s[:, 0], length[:, 0])
    if (pdir < 0).any():
        raise Fallback
    return node, pdir, dx, dy


_DECLINE_JIT = object()  # a kernel declined: the numpy path does the step
_DIR_LUT = np.full(256, -1, dtype=np.int8)
for _name, _code in DIR_CODE.items():
    _DIR_LUT[ord(_name)] = _code
_ORIENT_KEYS = np.array([int.from_bytes(k.encode("ascii"), "little") for k in ORIENT_CODE], dtype=np.uint64)
_ORIENT_CODES = np.array(list(ORIENT_CODE.values()), dtype=np.int8)


def _regular_pins_jit(tok: Tokens, pins: _PinTokens, table: NameTable):
    """_regular_pins in one compiled pass over the pins (the node lookup in it when the table is
    dense); _DECLINE_JIT on an offset float() alone parses."""
    n = pins.total
    node = np.empty(n, dtype=np.int64)
    pdir = np.empty(n, dtype=np.int8)
    dx, dy = np.empty(n), np.empty(n)
    dense = table.dense is not None
    if dense:
        base, size = table.dense_i64
        name_s = name_len = np.empty(0, dtype=tok.edges.dtype)
    else:
        base = size = np.zeros(1, dtype=np.int64)
        name_s, name_len = np.empty(n, dtype=tok.edges.dtype), np.empty(n, dtype=tok.edges.dtype)
    j = tok.jit
    got = j.regular_pins(tok.buf, tok.edges, pins.nd, pins.degree, _DIR_LUT, dense, base, size,
                         node, pdir, dx, dy, name_s, name_len)
    if got == j.FALLBACK:
        raise Fallback
    if got == j.LAYOUT:
        return None
    if got == j.DECLINE:
        return _DECLINE_JIT
    if (pdir < 0).any():
        raise Fallback
    if dense:
        j.gather(table.dense[2], node)  # the slots -> the nodes
    else:
        node = table.lookup_at(tok, name_s, name_len)
    return node, pdir, dx, dy


def _fast_finish(counts, degree, net_names, pin_node, pin_dir, pin_dx, pin_dy):
    num_nets = len(degree)
    net_start = np.concatenate([[0], np.cumsum(degree)]).astype(np.int64)
    if (pin_node < 0).any():
        raise Fallback
    unnamed = np.flatnonzero(np.equal(net_names, None))
    if len(unnamed):
        net_names[unnamed] = np.char.add("n", unnamed.astype(str)).astype(object)
    if "NumNets" in counts and counts["NumNets"] != num_nets:
        raise Fallback
    if "NumPins" in counts and counts["NumPins"] != len(pin_node):
        raise Fallback
    return net_names, net_start, pin_node, pin_dx, pin_dy, pin_dir


def _fast_pl(path: Path):
    """read_pl on the scanner: (tokens, name starts, name lengths, x, y, orient, fixed)."""
    tok = Tokens.read(path, FIXED_TOKENS)
    start = 3 if len(tok) and tok.equals("UCLA", np.zeros(1, np.int64))[0] else 0
    if start > len(tok):
        raise Fallback
    regular = _regular_pl(tok, start)
    if regular is not None:
        return (tok, *regular)
    nb = len(tok) - start
    colon = np.flatnonzero(tok.equals(":")[start:])
    fixed_any = tok.equals("/FIXED")[start:] | tok.equals("/FIXED_NI")[start:]
    structural = fixed_any.copy()
    structural[colon] = True
    if len(colon) and colon[-1] + 1 >= nb:
        raise Fallback
    structural[colon + 1] = True
    rest = np.flatnonzero(~structural) + start
    if len(rest) % 3:
        raise Fallback
    cs = np.cumsum(~structural, dtype=np.int32)
    before_colon = cs[colon].astype(np.int64)
    if (before_colon % 3).any():
        raise Fallback
    name_tok = rest[0::3]
    xy = tok.floats(rest[np.flatnonzero(np.arange(len(rest)) % 3)]).reshape(-1, 2)
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    orient = np.zeros(len(name_tok), dtype=np.int8)
    codes = tok.codes(colon + 1 + start, ORIENT_CODE)
    if (codes < 0).any():
        raise Fallback
    orient[before_colon // 3 - 1] = codes
    fixed = np.zeros(len(name_tok), dtype=bool)
    fixed[cs[np.flatnonzero(fixed_any)].astype(np.int64) // 3 - 1] = True
    return (tok, *tok.span(name_tok), x, y, orient, fixed)


def _regular_pl(tok: Tokens, start: int):
    """(name starts, name lengths, x, y, orient, fixed) when every line is `name x y : orient`
    (a /FIXED or /FIXED_NI after it or not); None when the layout is another."""
    flag_tok, _ = _flag_tokens(tok, start, FIXED_TOKENS)
    n_rest = len(tok) - start - len(flag_tok)
    owner = _flag_owners(flag_tok - start, n_rest, 5)
    if owner is None:
        return None
    n = n_rest // 5
    first = _record_tokens(start, n, 5, owner)
    name_s = np.empty(n, dtype=tok.edges.dtype)
    name_len = np.empty(n, dtype=tok.edges.dtype)
    xy = np.empty((n, 2))
    orient = np.empty(n, dtype=np.int8)
    if tok.jit is not None:  # one compiled pass; the numpy loop below where it declines
        got = tok.jit.regular_pl(tok.buf, tok.edges, first, _ORIENT_KEYS, _ORIENT_CODES, name_s, name_len, xy, orient)
        if got == tok.jit.FALLBACK:
            raise Fallback
        if got == tok.jit.LAYOUT:
            return None
        if got == tok.jit.OK:
            return _pl_result(name_s, name_len, xy, orient, owner)
    for a in range(0, n, scan._BATCH):
        s, length = tok.spans(first[a : a + scan._BATCH], 5)
        if not tok.equals_at(":", s[:, 3], length[:, 3]).all() or tok.equals_at(":", s[:, 0], length[:, 0]).any():
            return None  # the ':' tokens are not exactly the fourth of each record
        b = a + len(s)
        name_s[a:b], name_len[a:b] = s[:, 0], length[:, 0]
        xy[a:b] = tok.floats_at(s[:, 1:3].ravel(), length[:, 1:3].ravel()).reshape(-1, 2)
        orient[a:b] = tok.codes_at(s[:, 4], length[:, 4], ORIENT_CODE)
    return _pl_result(name_s, name_len, xy, orient, owner)


def _pl_result(name_s, name_len, xy, orient, owner):
    """_regular_pl's result from its records (Fallback on an unknown orientation)."""
    if (orient < 0).any():
        raise Fallback
    fixed = np.zeros(len(name_s), dtype=bool)
    fixed[owner] = True
    return name_s, name_len, xy[:, 0].copy(), xy[:, 1].copy(), orient, fixed


def _fast_placement(path: Path, design: Design, table: NameTable, require_all: bool) -> Placement:
    tok, name_s, name_len, x, y, orient, fixed = _fast_pl(path)
    n = design.num_nodes
    if len(table) != n:
        raise Fallback
    if table.same_order_at(tok, name_s, name_len):
        if _fresh_arrays_fit(design.placement, n, (x, y, orient, fixed)):
            return Placement(x, y, orient, fixed)  # every node, in order: what the scatter below gives
        idx = np.arange(len(name_s), dtype=np.int64)
    else:
        idx = table.lookup_at(tok, name_s, name_len)
    if (idx < 0).any():
        raise Fallback
    if len(idx) and np.bincount(idx, minlength=n).max() > 1:
        raise Fallback
    if require_all and len(idx) != n:
        raise Fallback
    p = design.placement
    px = p.x.copy() if len(p.x) == n else np.zeros(n)
    py = p.y.copy() if len(p.y) == n else np.zeros(n)
    po = p.orient.copy() if len(p.orient) == n else np.zeros(n, np.int8)
    pf = p.fixed_flag.copy() if len(p.fixed_flag) == n else np.zeros(n, bool)
    px[idx], py[idx], po[idx], pf[idx] = x, y, orient, fixed
    return Placement(px, py, po, pf)


def _fresh_arrays_fit(p: Placement, n: int, arrays: tuple[np.ndarray, ...]) -> bool:
    """Whether the placement's arrays have n items each and the dtypes of `arrays` (x, y, orient,
    fixed): then writing all n into copies of them gives `arrays` themselves."""
    have = (p.x, p.y, p.orient, p.fixed_flag)
    return all(len(h) == n and h.dtype == a.dtype and len(a) == n for h, a in zip(have, arrays, strict=True))
