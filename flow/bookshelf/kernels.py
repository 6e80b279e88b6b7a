"""Compiled passes of the Bookshelf fast path (numba): one pass per token or per record.

The numpy fast path (:mod:`flow.bookshelf.scan`) makes every pin's fields in several passes over
temporaries (gathers of token edges, masks, a factorize of the numbers, the name words); here each
of these is one loop that reads the bytes once: the tokenizer writes token edges and the marker
words' hits as it goes, the record kernels check a line's layout, parse its numbers straight from
the bytes and look its node name up in the dense table in the same step.
Why numba (a dependency): it compiles these loops from Python source at first use (cached on disk),
with no C++ toolchain at install time. The numpy path stays, for small files (numba's import and
cache load cost more than they save there) and where numba is missing (``available()``).

Same results as the numpy path by construction: a number is parsed here only where Clinger's fast
path is exact (at most 18 digits, mantissa below 2**53, at most 22 decimals: one correctly rounded
division, the value ``float()`` gives); any other token makes a kernel answer DECLINE and the caller
takes the numpy path for that step. Kernels return a status instead of raising.
"""

from __future__ import annotations

import numpy as np

try:
    import numba
except ImportError:  # the numpy fast path works without it
    numba = None

OK, LAYOUT, DECLINE, FALLBACK = 0, 1, 2, 3  # statuses: done; not this layout; numpy path; reference path
_P10 = np.array([10.0**k for k in range(23)])  # exact: 10**22 is the largest exact power
_MAX_MANT = 2**53


def available() -> bool:
    return numba is not None


def _jit(fn):
    return numba.njit(cache=True, nogil=True)(fn) if numba is not None else fn


# ----- tokens ----------------------------------------------------------------------------------


def _is_mark(raw, s, length, marks, mark_len, m):
    """Whether the token of `length` bytes at raw[s + 1] is the mark word m."""
    if mark_len[m] != length:
        return False
    for j in range(1, length):
        if raw[s + 1 + j] != marks[m, j]:
            return False
    return True


_is_mark = _jit(_is_mark)


def _tokenize(raw, n, lead, edges, marks, mark_len, hits, nhits):
    """Token edges (data offsets: raw[1 : n + 1] is the data) into `edges`; the index of every token
    equal to mark word m into hits[m] (nhits[m] of them; lead[c]: some mark starts with byte c).
    Returns the number of edges, -1 on a byte the fast path leaves alone (a control byte other
    than whitespace, non-ASCII)."""
    k = 0
    s = -1
    for i in range(n + 1):
        c = raw[i + 1]  # raw[n + 1] is a separator
        if c == 32 or c == 10 or c == 9 or c == 13:
            if s >= 0:
                edges[k] = s
                edges[k + 1] = i
                if lead[raw[s + 1]]:
                    for m in range(len(mark_len)):
                        if _is_mark(raw, s, i - s, marks, mark_len, m):
                            hits[m, nhits[m]] = k // 2
                            nhits[m] += 1
                k += 2
                s = -1
        elif c < 32 or c >= 127:
            return -1
        elif s < 0:
            s = i
    return k


tokenize = _jit(_tokenize)


# ----- numbers and names -----------------------------------------------------------------------


def _parse(buf, a, b):
    """(value, ok) of the token buf[a:b]: ok where Clinger's fast path gives float()'s value."""
    i = a
    neg = False
    if buf[i] == 45 or buf[i] == 43:
        neg = buf[i] == 45
        i += 1
    mant = 0
    ndig = 0
    frac = 0
    dot = False
    while i < b:
        c = buf[i]
        if 48 <= c <= 57:
            if ndig < 18:
                mant = mant * 10 + (c - 48)
            ndig += 1
            if dot:
                frac += 1
        elif c == 46 and not dot:
            dot = True
        else:
            return 0.0, False
        i += 1
    if ndig == 0 or ndig > 18 or mant >= _MAX_MANT or frac > 22:
        return 0.0, False
    v = mant / _P10[frac]
    return (-v if neg else v), True


_parse = _jit(_parse)


def _floats(buf, s, length, out):
    """out[i]: the number of the token at s[i] of length[i] bytes; the count of tokens it cannot
    parse exactly (NaN in out)."""
    bad = 0
    for i in range(len(s)):
        v, ok = _parse(buf, s[i], s[i] + length[i])
        if not ok:
            v = np.nan
            bad += 1
        out[i] = v
    return bad


floats = _jit(_floats)


def _key(buf, a, length):
    """The token's bytes as a zero-padded little-endian uint64 (tokens of up to 8 bytes)."""
    w = np.uint64(0)
    for j in range(min(length, 8)):
        w |= np.uint64(buf[a + j]) << np.uint64(8 * j)
    return w


_key = _jit(_key)


def _code(buf, a, length, keys, codes):
    """The code of the token (names of up to 8 bytes as `keys`), -1 where not one of them."""
    if length > 8:
        return -1
    w = _key(buf, a, length)
    for j in range(len(keys)):
        if keys[j] == w:
            return codes[j]
    return -1


_code = _jit(_code)


def _is_colon(buf, edges, t):
    return edges[2 * t + 1] - edges[2 * t] == 1 and buf[edges[2 * t]] == 58


_is_colon = _jit(_is_colon)


def _number(buf, a, length):
    """The number of a name that is one non-digit byte and a canonical decimal of 1 to 7 digits;
    -1 where the name is not that (scan._digits' rule)."""
    if length < 2 or length > 8:
        return -1
    if 48 <= buf[a] <= 57:
        return -1
    if length > 2 and buf[a + 1] == 48:
        return -1
    num = 0
    for j in range(1, length):
        c = buf[a + j]
        if c < 48 or c > 57:
            return -1
        num = num * 10 + (c - 48)
    return num


_number = _jit(_number)


def _dense_lookup(buf, a, length, base, size, slot):
    """The index of the name in the dense table (scan._dense_table), -1 where absent."""
    num = _number(buf, a, length)
    if num < 0:
        return -1
    c = buf[a]
    return slot[base[c] + min(num, size[c])]


_dense_lookup = _jit(_dense_lookup)


def _dense_sizes(buf, s, length, num, size):
    """num[i]: the number of name i, size[c]: 1 + the largest number after letter c; False where
    a name is not a letter + a number."""
    for i in range(len(s)):
        v = _number(buf, s[i], length[i])
        if v < 0:
            return False
        num[i] = v
        c = buf[s[i]]
        size[c] = max(size[c], v + 1)
    return True


dense_sizes = _jit(_dense_sizes)


def _dense_fill(buf, s, num, base, slot):
    """slot[base[letter] + number] = i for every name i; False on a duplicate name."""
    for i in range(len(s)):
        j = base[buf[s[i]]] + num[i]
        if slot[j] >= 0:
            return False
        slot[j] = i
    return True


dense_fill = _jit(_dense_fill)


def _dense_lookups(buf, s, length, base, size, slot, out):
    """out[i]: the dense table's index of the token at s[i] (-1 where absent)."""
    for i in range(len(s)):
        out[i] = _dense_lookup(buf, s[i], length[i], base, size, slot)


dense_lookups = _jit(_dense_lookups)


def _words(buf, s, length, out):
    """out[i, j]: bytes 8j to 8j + 7 of token i, zero-padded (tokens cut to out's width)."""
    nw = out.shape[1]
    for i in range(len(s)):
        for j in range(nw):
            rem = length[i] - 8 * j
            out[i, j] = _key(buf, s[i] + 8 * j, rem) if rem > 0 else np.uint64(0)


words = _jit(_words)


def _same_words(buf, s, length, ref):
    """Whether the tokens at `s` are exactly the names in `ref` (zero-padded words, see words)."""
    nw = ref.shape[1]
    for i in range(len(s)):
        if length[i] > 8 * nw:
            return False
        for j in range(nw):
            rem = length[i] - 8 * j
            w = _key(buf, s[i] + 8 * j, rem) if rem > 0 else np.uint64(0)
            if w != ref[i, j]:
                return False
    return True


same_words = _jit(_same_words)


# ----- records ---------------------------------------------------------------------------------


def _records(buf, edges, first, per, cols, name_s, name_len, num):
    """Records of `per` tokens from the tokens `first`: the first token's span, the numbers of the
    tokens `cols` (num[i, j]). FALLBACK when a record runs past the last token, DECLINE on a
    number parsed only by float()."""
    ntok = len(edges) // 2
    for i in range(len(first)):
        t = first[i]
        if t < 0 or t + per > ntok:
            return FALLBACK
        name_s[i] = edges[2 * t]
        name_len[i] = edges[2 * t + 1] - edges[2 * t]
        for j in range(len(cols)):
            u = t + cols[j]
            v, ok = _parse(buf, edges[2 * u], edges[2 * u + 1])
            if not ok:
                return DECLINE
            num[i, j] = v
    return OK


records = _jit(_records)


def _net_heads(buf, edges, nd, named, degree, out):
    """Every net `NetDegree : d [name]` (`nd`: its NetDegree tokens): degree[k] = d, and when
    `named` the name tokens into `out` (see text). (status, bytes written); FALLBACK when a ':'
    is missing or the last net runs past the end, DECLINE on a degree float() alone parses."""
    ntok = len(edges) // 2
    k = 0
    for i in range(len(nd)):
        t = nd[i]
        if t + 3 + named > ntok or not _is_colon(buf, edges, t + 1):
            return FALLBACK, k
        v, ok = _parse(buf, edges[2 * t + 4], edges[2 * t + 5])
        if not ok or v < 0 or v != np.floor(v):
            return DECLINE, k
        degree[i] = np.int64(v)
        if named:
            a, b = edges[2 * t + 6], edges[2 * t + 7]
            for j in range(a, b):
                out[k] = buf[j]
                k += 1
            out[k] = 10
            k += 1
    return OK, k


net_heads = _jit(_net_heads)


def _regular_pins(buf, edges, nd, degree, dir_lut, dense, base, size, node, pdir, dx, dy, name_s, name_len):
    """Every pin `name dir : dx dy` of every net `NetDegree : d name` (nd: its NetDegree token;
    pin j of net k at token nd[k] + 4 + 5 j): its direction code (dir_lut of a one-byte token,
    -1 otherwise), offsets and, when `dense`, its node's slot in the dense table (0, a slot holding
    -1, where the name is not a letter + a number; see gather); else the name's span.
    LAYOUT when some pin has no ':' there, FALLBACK when a pin runs past the last token, DECLINE
    on an offset float() alone parses."""
    ntok = len(edges) // 2
    p = 0
    status = OK
    for k in range(len(nd)):
        t = nd[k] + 4
        for _ in range(degree[k]):
            if t + 5 > ntok:
                return FALLBACK
            if not _is_colon(buf, edges, t + 2):
                return LAYOUT
            a = edges[2 * t]
            n = edges[2 * t + 1] - a
            if dense:
                num = _number(buf, a, n)
                node[p] = 0 if num < 0 else base[buf[a]] + min(num, size[buf[a]])
            else:
                name_s[p] = a
                name_len[p] = n
            d = edges[2 * t + 2]
            pdir[p] = dir_lut[buf[d]] if edges[2 * t + 3] - d == 1 else -1
            x, okx = _parse(buf, edges[2 * t + 6], edges[2 * t + 7])
            y, oky = _parse(buf, edges[2 * t + 8], edges[2 * t + 9])
            if not (okx and oky):
                status = DECLINE  # still checks every pin's ':' (LAYOUT first)
            dx[p] = x
            dy[p] = y
            p += 1
            t += 5
    return status


def _gather(slot, idx):
    """idx[i] = slot[idx[i]] in place: a pass of independent loads alone (the table's cache misses
    overlap; mixed into the parsing loop they do not)."""
    for i in range(len(idx)):
        idx[i] = slot[idx[i]]


gather = _jit(_gather)
regular_pins = _jit(_regular_pins)


def _regular_pl(buf, edges, first, keys, codes, name_s, name_len, xy, orient):
    """Every line `name x y : orient` (tokens from `first`): name span, x, y, orientation code
    (-1 where unknown). LAYOUT when the ':' tokens are not exactly the fourth of each record,
    FALLBACK when a record runs past the last token, DECLINE on a number float() alone parses."""
    ntok = len(edges) // 2
    status = OK
    for i in range(len(first)):
        t = first[i]
        if t < 0 or t + 5 > ntok:
            return FALLBACK
        if not _is_colon(buf, edges, t + 3) or _is_colon(buf, edges, t):
            return LAYOUT
        a = edges[2 * t]
        name_s[i] = a
        name_len[i] = edges[2 * t + 1] - a
        x, okx = _parse(buf, edges[2 * t + 2], edges[2 * t + 3])
        y, oky = _parse(buf, edges[2 * t + 4], edges[2 * t + 5])
        if not (okx and oky):
            status = DECLINE
        xy[i, 0] = x
        xy[i, 1] = y
        o = edges[2 * t + 8]
        orient[i] = _code(buf, o, edges[2 * t + 9] - o, keys, codes)
    return status


regular_pl = _jit(_regular_pl)
