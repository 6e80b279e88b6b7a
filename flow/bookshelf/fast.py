"""The fast Bookshelf parsers, on the byte-level tokenizer :mod:`flow.bookshelf.scan`: no Python
string per token; tokens are byte offsets, numbers are parsed from digit bytes, names are matched
as 8-byte words (in large designs by compiled loops, :mod:`flow.bookshelf.kernels`).

They give arrays identical to :mod:`flow.bookshelf.reference` on the layouts they know and raise
:class:`Fallback` (with the reason) on anything else, a bad file included: they never report an
input error themselves; the reference parser then reads the file and names the line. Any other
exception is a bug here and surfaces as one (:mod:`flow.bookshelf.reader` catches Fallback only).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from flow.bookshelf import scan
from flow.bookshelf.scan import Fallback, NameTable, Tokens
from flow.bookshelf.text import FIXED_TOKENS, TERMINAL_TOKENS, header, scatter_placement
from flow.design import DIR_CODE, ORIENT_CODE, Design, Placement
from flow.errors import BookshelfError

log = logging.getLogger(__name__)


def _header(path: Path, tok: Tokens, kind: str, keys: tuple[str, ...]) -> tuple[dict[str, int], int]:
    """(header counts, index of the first body token), from the first 64 tokens."""
    head = tok.head(64)
    try:
        counts, start = header(path, head, kind, keys)
    except BookshelfError as exc:
        raise Fallback(f"header: {exc.args[0] if exc.args else exc}") from None
    if len(head) < len(tok) and start + 6 > len(head):
        raise Fallback("a header longer than the 64 tokens looked at")
    return counts, start


def _int_at(tok: Tokens, s: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Non-negative integers (as written by to_int's checks); Fallback otherwise."""
    f = tok.floats_at(s, length)
    if (f != np.round(f)).any() or (f < 0).any():
        raise Fallback("a net degree that is no non-negative integer")
    return f.astype(np.int64)


def read_nodes(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, NameTable]:
    """reference.read_nodes on the scanner; the last item is a NameTable instead of a pandas Index."""
    tok = Tokens.read(path, TERMINAL_TOKENS)
    counts, start = _header(path, tok, "nodes", ("NumNodes", "NumTerminals"))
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
        raise Fallback("node lines other than 'name width height [terminal]'")
    n = n_rest // 3
    terminal = np.zeros(n, dtype=bool)
    terminal_ni = np.zeros(n, dtype=bool)
    terminal[owner] = True
    terminal_ni[owner[is_ni]] = True
    name_s, name_len, size = _records(tok, _record_tokens(start, n, 3, owner), 3, (1, 2))
    width, height = size[:, 0].copy(), size[:, 1].copy()
    if "NumNodes" in counts and counts["NumNodes"] != n:
        raise Fallback("NumNodes disagrees with the node lines")
    if "NumTerminals" in counts and counts["NumTerminals"] != int(terminal.sum()):
        raise Fallback("NumTerminals disagrees with the node lines")
    if (width < 0).any() or (height < 0).any() or (~terminal & ((width == 0) | (height == 0))).any():
        raise Fallback("a negative size, or a movable node without area")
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


def _records(tok: Tokens, first: np.ndarray, per: int,
             numeric: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
            raise Fallback("a record runs past the last token")
        if got == tok.jit.OK:
            return name_s, name_len, num
    for a in range(0, n, scan._BATCH):
        s, length = tok.spans(first[a : a + scan._BATCH], per)
        b = a + len(s)
        name_s[a:b], name_len[a:b] = s[:, 0], length[:, 0]
        num[a:b] = tok.floats_at(s[:, cols].ravel(), length[:, cols].ravel()).reshape(-1, len(cols))
    return name_s, name_len, num


def read_nets(path: Path, table: NameTable) -> tuple[np.ndarray, ...]:
    """reference.read_nets on the scanner, pin names matched against `table`."""
    tok = Tokens.read(path, ("NetDegree",))
    counts, start = _header(path, tok, "nets", ("NumNets", "NumPins"))
    nb = len(tok) - start
    nd_abs = tok.find("NetDegree", start)
    nd = nd_abs - start
    if nb and (len(nd) == 0 or nd[0] != 0):
        raise Fallback("the body does not start with NetDegree")
    num_nets = len(nd)
    if num_nets and (nd[-1] + 2 >= nb):
        raise Fallback("a truncated last NetDegree line")
    degree, name_texts = _net_heads(tok, nd_abs, num_nets > 0 and nd[-1] + 3 < nb)
    seg_end = np.append(nd[1:], nb)
    if num_nets and ((seg_end - nd) == 4 + 5 * degree).all():
        pins = _regular_pins(tok, _PinTokens(nd_abs, degree), table)
        if pins is not None:
            return _finish_nets(counts, degree, scan.names_from_text(name_texts, num_nets), *pins)
    return _finish_nets(counts, degree, *_general_pins(tok, start, nd, degree, table))


def _general_pins(tok: Tokens, start: int, nd: np.ndarray, degree: np.ndarray,
                  table: NameTable) -> tuple[np.ndarray, ...]:
    """(net names, pin_node, pin_dir, pin_dx, pin_dy) of any layout (nets named or not, pins with
    offsets or not): the reference parser's masks over the body tokens from `start`."""
    nb = len(tok) - start
    seg_start = nd + 3
    seg_end = np.append(nd[1:], nb)
    colon = tok.equals(":")[start:]
    colon[nd + 1] = False
    ccum = np.concatenate([[0], np.cumsum(colon, dtype=np.int32)])
    extra = (seg_end - seg_start) - 2 * degree - 3 * (ccum[seg_end] - ccum[seg_start])
    if len(nd) and ((extra < 0) | (extra > 1)).any():
        raise Fallback("a NetDegree disagrees with its pin lines")
    has_name = extra == 1
    structural = np.zeros(nb, dtype=bool)
    structural[nd] = structural[nd + 1] = structural[nd + 2] = True
    structural[seg_start[has_name]] = True
    cpos = np.flatnonzero(colon)
    structural[cpos] = True
    if len(cpos) and (cpos[-1] + 2 >= nb):
        raise Fallback("a truncated pin offset at the end")
    structural[cpos + 1] = structural[cpos + 2] = True
    rest = np.flatnonzero(~structural) + start
    if len(rest) != 2 * int(degree.sum()):
        raise Fallback("pin lines other than 'node dir [: dx dy]'")
    pin_tok = rest[0::2]
    pin_dir = tok.codes(rest[1::2], DIR_CODE)
    before = np.cumsum(~structural, dtype=np.int32)[cpos].astype(np.int64)
    if (before % 2).any() or (pin_dir < 0).any():
        raise Fallback("a pin offset out of place or an unknown pin direction")
    pin_dx = np.zeros(len(pin_tok))
    pin_dy = np.zeros(len(pin_tok))
    owner = before // 2 - 1
    pin_dx[owner] = tok.floats(cpos + 1 + start)
    pin_dy[owner] = tok.floats(cpos + 2 + start)
    net_names = np.empty(len(nd), dtype=object)
    net_names[has_name] = tok.strings(seg_start[has_name] + start)
    return net_names, table.lookup(tok, pin_tok), pin_dir, pin_dx, pin_dy


def _net_heads(tok: Tokens, nd: np.ndarray, named: bool) -> tuple[np.ndarray, list]:
    """(degree, name texts) of the nets whose `NetDegree` tokens are `nd`: each must be followed
    by ':' and a degree (Fallback otherwise); the texts (see scan.names_from_text) hold the token
    after them when `named`."""
    n = len(nd)
    degree = np.empty(n, dtype=np.int64)
    if tok.jit is not None:
        out = np.empty(tok.size + n + 1 if named else 1, dtype=np.uint8)  # only the pages written are touched
        got, m = tok.jit.net_heads(tok.buf, tok.edges, nd, int(named), degree, out)
        if got == tok.jit.FALLBACK:
            raise Fallback("a NetDegree line other than 'NetDegree : <degree>'")
        if got == tok.jit.OK:
            return degree, [out[:m]] if named else []
    texts = []
    k = 4 if named else 3
    for a in range(0, n, scan._BATCH):
        s, length = tok.spans(nd[a : a + scan._BATCH], k)
        if not tok.equals_at(":", s[:, 1], length[:, 1]).all():
            raise Fallback("a NetDegree line other than 'NetDegree : <degree>'")
        degree[a : a + len(s)] = _int_at(tok, s[:, 2], length[:, 2])
        if named:
            texts.append(tok.name_text(s[:, 3], length[:, 3]))
    return degree, texts


class _PinTokens:
    """Token index of each pin's name when every net is `NetDegree : d name` and d pin lines of
    five tokens (`nd`: the NetDegree token of each net), made for one range of pins at a time."""

    def __init__(self, nd: np.ndarray, degree: np.ndarray) -> None:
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


def _regular_pins(tok: Tokens, pins: _PinTokens, table: NameTable) -> tuple[np.ndarray, ...] | None:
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
        raise Fallback("an unknown pin direction")
    return node, pdir, dx, dy


_DECLINE_JIT = object()  # a kernel declined: the numpy path does the step
_DIR_LUT = np.full(256, -1, dtype=np.int8)
for _name, _code in DIR_CODE.items():
    _DIR_LUT[ord(_name)] = _code
_ORIENT_KEYS = np.array([int.from_bytes(k.encode("ascii"), "little") for k in ORIENT_CODE], dtype=np.uint64)
_ORIENT_CODES = np.array(list(ORIENT_CODE.values()), dtype=np.int8)


def _regular_pins_jit(tok: Tokens, pins: _PinTokens, table: NameTable) -> tuple[np.ndarray, ...] | object | None:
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
        raise Fallback("a pin line runs past the last token")
    if got == j.LAYOUT:
        return None
    if got == j.DECLINE:
        return _DECLINE_JIT
    if (pdir < 0).any():
        raise Fallback("an unknown pin direction")
    if dense:
        j.gather(table.dense[2], node)  # the slots -> the nodes
    else:
        node = table.lookup_at(tok, name_s, name_len)
    return node, pdir, dx, dy


def _finish_nets(counts: dict[str, int], degree: np.ndarray, net_names: np.ndarray, pin_node: np.ndarray,
                 pin_dir: np.ndarray, pin_dx: np.ndarray, pin_dy: np.ndarray) -> tuple[np.ndarray, ...]:
    """reference._finish_nets on the looked-up pins: unnamed nets named, the header counts checked."""
    num_nets = len(degree)
    net_start = np.concatenate([[0], np.cumsum(degree)]).astype(np.int64)
    if (pin_node < 0).any():
        raise Fallback("a pin of an unknown node")
    unnamed = np.flatnonzero(np.equal(net_names, None))
    if len(unnamed):
        net_names[unnamed] = np.char.add("n", unnamed.astype(str)).astype(object)
    if "NumNets" in counts and counts["NumNets"] != num_nets:
        raise Fallback("NumNets disagrees with the nets")
    if "NumPins" in counts and counts["NumPins"] != len(pin_node):
        raise Fallback("NumPins disagrees with the pins")
    return net_names, net_start, pin_node, pin_dx, pin_dy, pin_dir


def read_pl(path: Path, check_unique: bool = True) -> tuple[np.ndarray, ...]:
    """reference.read_pl on the scanner: (names, x, y, orient, fixed)."""
    tok, name_s, name_len, x, y, orient, fixed = _pl_records(path)
    if check_unique:
        NameTable.from_spans(tok, name_s, name_len)  # Fallback on a duplicate name
    return tok.strings_at(name_s, name_len), x, y, orient, fixed


def _pl_records(path: Path) -> tuple:
    """The `.pl` on the scanner: (tokens, name starts, name lengths, x, y, orient, fixed)."""
    tok = Tokens.read(path, FIXED_TOKENS)
    start = 3 if len(tok) and tok.equals("UCLA", np.zeros(1, np.int64))[0] else 0
    if start > len(tok):
        raise Fallback("a truncated header")
    regular = _regular_pl(tok, start)
    if regular is not None:
        return (tok, *regular)
    return (tok, *_general_pl(tok, start))


def _general_pl(tok: Tokens, start: int) -> tuple[np.ndarray, ...]:
    """(name starts, name lengths, x, y, orient, fixed) of lines `name x y [: orient] [/FIXED]` in
    any mix: the reference parser's masks over the body tokens from `start`."""
    nb = len(tok) - start
    colon = np.flatnonzero(tok.equals(":")[start:])
    fixed_any = tok.equals("/FIXED")[start:] | tok.equals("/FIXED_NI")[start:]
    structural = fixed_any.copy()
    structural[colon] = True
    if len(colon) and colon[-1] + 1 >= nb:
        raise Fallback("a truncated orientation at the end")
    structural[colon + 1] = True
    rest = np.flatnonzero(~structural) + start
    cs = np.cumsum(~structural, dtype=np.int32)
    before_colon = cs[colon].astype(np.int64)
    before_flag = cs[np.flatnonzero(fixed_any)].astype(np.int64)
    if len(rest) % 3 or not _after_records(before_colon) or not _after_records(before_flag):
        raise Fallback("placement lines other than 'name x y [: orient] [/FIXED]'")
    name_tok = rest[0::3]
    xy = tok.floats(rest[np.flatnonzero(np.arange(len(rest)) % 3)]).reshape(-1, 2)
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    orient = np.zeros(len(name_tok), dtype=np.int8)
    codes = tok.codes(colon + 1 + start, ORIENT_CODE)
    if (codes < 0).any():
        raise Fallback("an unknown orientation")
    orient[before_colon // 3 - 1] = codes
    fixed = np.zeros(len(name_tok), dtype=bool)
    fixed[before_flag // 3 - 1] = True
    return (*tok.span(name_tok), x, y, orient, fixed)


def _after_records(before: np.ndarray) -> bool:
    """Whether each of some tokens follows a whole record of 3 (`before`: the record tokens before each)."""
    return not ((before % 3).any() or (before == 0).any())


def _regular_pl(tok: Tokens, start: int) -> tuple[np.ndarray, ...] | None:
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
            raise Fallback("a placement record runs past the last token")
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


def _pl_result(name_s: np.ndarray, name_len: np.ndarray, xy: np.ndarray, orient: np.ndarray,
               owner: np.ndarray) -> tuple[np.ndarray, ...]:
    """_regular_pl's result from its records (Fallback on an unknown orientation)."""
    if (orient < 0).any():
        raise Fallback("an unknown orientation")
    fixed = np.zeros(len(name_s), dtype=bool)
    fixed[owner] = True
    return name_s, name_len, xy[:, 0].copy(), xy[:, 1].copy(), orient, fixed


def read_placement(path: Path, design: Design, table: NameTable, require_all: bool) -> Placement:
    """reference.read_placement on the scanner, node names matched against `table` (the design's)."""
    tok, name_s, name_len, x, y, orient, fixed = _pl_records(path)
    n = design.num_nodes
    if len(table) != n:
        raise Fallback("a name table of another design")
    if table.same_order_at(tok, name_s, name_len):
        if _fresh_arrays_fit(design.placement, n, (x, y, orient, fixed)):
            return Placement(x, y, orient, fixed)  # every node, in order: what the scatter below gives
        idx = np.arange(len(name_s), dtype=np.int64)
    else:
        idx = table.lookup_at(tok, name_s, name_len)
    if (idx < 0).any():
        raise Fallback("an unknown node")
    if len(idx) and np.bincount(idx, minlength=n).max() > 1:
        raise Fallback("a node listed twice")
    if require_all and len(idx) != n:
        raise Fallback("some nodes not listed")
    return scatter_placement(design.placement, n, idx, (x, y, orient, fixed))


def _fresh_arrays_fit(p: Placement, n: int, arrays: tuple[np.ndarray, ...]) -> bool:
    """Whether the placement's arrays have n items each and the dtypes of `arrays` (x, y, orient,
    fixed): then writing all n into copies of them gives `arrays` themselves."""
    have = (p.x, p.y, p.orient, p.fixed_flag)
    return all(len(h) == n and h.dtype == a.dtype and len(a) == n for h, a in zip(have, arrays, strict=True))
