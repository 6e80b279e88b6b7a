"""Byte-level vectorised tokenizer for Bookshelf files: no Python object per token.

A file's bytes are read into one buffer; tokens are (start, end) offsets found from the
whitespace mask, a cache-sized chunk at a time (the few marker words a layout needs, such as
NetDegree, are found in the same pass). A line of a known layout is one fixed-size record of
token offsets (one gather); all work on tokens goes a cache-sized batch at a time. Numbers are
parsed from the digit bytes (exact where Clinger's fast path is exact, ``float()`` for the few
other tokens); names are compared as zero-padded 8-byte words (a letter + a decimal number read
by SWAR arithmetic into a dense table, or a hash to search, then an exact word-by-word check).
Only the names a design keeps (node and net names) ever become Python strings, through one
compact text and one split.

Anything outside what this path handles (non-ASCII bytes, control characters, an input error of
any kind) raises :class:`Fallback`: the reference parser then reads the file and locates the error.

In a design of KERNELS_FROM bytes or more the hot passes (tokenizing, the records of a regular
layout, the dense name table) are compiled loops instead (:mod:`flow.bookshelf.kernels`, numba;
``Tokens.jit``), with the same results; the numpy passes stay for small designs and where numba is
missing, and take over any step a kernel declines.
"""

from __future__ import annotations

import contextlib
import gzip
import os
import re
import zlib
from pathlib import Path

import numpy as np


class Fallback(Exception):
    """The fast path declines this file, for the reason given (``str(exc)``): a layout or an input
    error it leaves to the reference parser (:mod:`flow.bookshelf.reader` reads the file with
    that). Raised only where the fast path knows it does not handle the input; anything else it
    raises is a bug and is not caught."""


# byte classes: 0 whitespace that str.split() and splitlines() agree on, 1 token byte,
# 2 anything the fast path leaves to the reference reader (other control bytes, non-ASCII)
_CLASS = bytes(0 if b in (9, 10, 13, 32) else 2 if (b < 32 or b >= 127) else 1 for b in range(256))
_COMMENT = re.compile(rb"#[^\n]*")
_CHUNK = 1 << 18  # bytes per tokenizing chunk (ends at a line break): temporaries that stay in cache
_BATCH = 1 << 15  # tokens per batch of number parsing / name lookup: temporaries that stay in cache
_SMALL_PAGES_FROM = 100 << 20  # bytes of Bookshelf files from which arrays go on ordinary pages
_PAD = 264  # zero bytes after the data, so that fixed-width gathers never run off the end
_NAME_WORDS = 4  # tokens of up to 31 bytes become str through zero-padded words
_NEWLINE_AT = np.array([10 << (8 * k) for k in range(8)], dtype=np.uint64)  # '\n' as byte k of a word
_P10_INT = 10 ** np.arange(19, dtype=np.int64)
_P10_FLOAT = np.array([10.0**k for k in range(23)])  # exact: 10**22 is the largest exact power
_MIX = np.uint64(0x9E3779B97F4A7C15)
_HIGH = np.uint64(0x8080808080808080)
_SWAR_GE0 = np.uint64(0x5050505050505050)  # byte + 0x50 has its high bit set iff byte >= '0'
_SWAR_LE9 = np.uint64(0x4646464646464646)  # byte + 0x46 has its high bit clear iff byte <= '9'
# a name of L <= 8 bytes: its L - 1 digits shifted to the top of the word, '0' bytes below them
_DIGIT_SHIFT = np.array([64] + [72 - 8 * n for n in range(1, 9)] + [64] * 7, dtype=np.uint64)
_ZERO_FILL = np.array([0] + [0x3030303030303030 >> (8 * n - 8) for n in range(1, 9)] + [0] * 7, dtype=np.uint64)
_LOW_NIBBLES = np.uint64(0x0F0F0F0F0F0F0F0F)
_MASK = np.array([(1 << (8 * k)) - 1 for k in range(8)] + [2**64 - 1], dtype=np.uint64)  # low k bytes
# bytes of a design (or of a file read alone) from which its passes are the compiled ones
# (flow.bookshelf.kernels): numba's import and first cache load cost about 0.5-0.8 s of a fresh
# process (it imports scipy), about what they save on a design of 50-100 MB; below 8 MB, where
# they would cost a `flow info` several times its read, the numpy passes stay
KERNELS_FROM = 8 << 20
_design_size = 0  # bytes of the design being read (see design_bytes)


@contextlib.contextmanager
def design_bytes(nbytes: int):
    """Within: every file read counts as one of a design of `nbytes` (see kernels_for)."""
    global _design_size
    before, _design_size = _design_size, nbytes
    try:
        yield
    finally:
        _design_size = before


def kernels_for(n: int):
    """The compiled kernels module for a file of n bytes (in the design being read, see
    design_bytes); None below KERNELS_FROM or where numba is missing."""
    if max(n, _design_size) < KERNELS_FROM:
        return None
    from flow.bookshelf import kernels

    return kernels if kernels.available() else None


def read_bytes(path: Path) -> bytes:
    """The file's bytes, plain or gzip (as ``read_text``, without decoding); Fallback on any error."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise Fallback(f"cannot read it ({type(exc).__name__}: {exc})") from None
    return _gunzip(raw) if raw[:2] == b"\x1f\x8b" else raw


def _gunzip(data: bytes) -> bytes:
    """The inflated gzip `data`; Fallback when it is corrupt or truncated."""
    try:
        return gzip.decompress(data)
    except (OSError, EOFError, zlib.error) as exc:
        raise Fallback(f"cannot read it ({type(exc).__name__}: {exc})") from None


def _read_raw(path: Path) -> tuple[bytearray, int] | None:
    """The file in the tokenizer's layout (see Tokens), read once: a plain file without comments
    straight into it, one with comments or gzip through a copy of its bytes; None when it changed
    while read (Tokens(read_bytes(path)) then handles it)."""
    try:
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            raw = bytearray(size + 2 + _PAD)
            got = fh.readinto(memoryview(raw)[1 : size + 1])
            if got != size or fh.read(1):
                return None
    except OSError as exc:
        raise Fallback(f"cannot read it ({type(exc).__name__}: {exc})") from None
    if raw[1:3] == b"\x1f\x8b":
        return _layout(_gunzip(bytes(memoryview(raw)[1 : size + 1])))
    if raw.find(b"#", 1, size + 1) >= 0:
        return _layout(bytes(memoryview(raw)[1 : size + 1]))
    raw[0] = raw[size + 1] = 10
    return raw, size


@contextlib.contextmanager
def page_size_for(nbytes: int):
    """Within: numpy's large arrays on ordinary pages when reading files of `nbytes` or more.
    numpy asks for transparent huge pages on every array of 4 MB or more; on a heap just
    fragmented by millions of small objects (a str.split of the same files), each such fault can
    stall on compaction: on the bigblue4-scale design (299 MB) that is 1-1.5 s of system time of
    a 5-7 s read; on the adaptec1-like one (29 MB) huge pages are a few percent faster."""
    try:
        from numpy._core import multiarray
    except ImportError:  # numpy 1.x
        from numpy.core import multiarray  # type: ignore[no-redef]
    setter = getattr(multiarray, "_set_madvise_hugepage", None)
    if setter is None or nbytes < _SMALL_PAGES_FROM:
        yield
        return
    before = setter(False)
    try:
        yield
    finally:
        setter(before)


def _layout(data: bytes) -> tuple[bytearray, int]:
    """(raw, n): the data, comments removed (n bytes), as the tokenizer reads it: a separator,
    the data, a separator, _PAD zero bytes."""
    if b"#" in data:
        data = _COMMENT.sub(b"", data)
    n = len(data)
    raw = bytearray(n + 2 + _PAD)
    raw[1 : n + 1] = data
    raw[0] = raw[n + 1] = 10
    return raw, n


class Tokens:
    """The whitespace-separated tokens of a file's bytes, comments removed.

    ``edges`` holds every token's start and (exclusive) end offset, interleaved (int32 below
    2 GB); ``start`` / ``end`` are views of it, ``first`` the first byte of every token, all made
    in one pass over cache-sized chunks. ``length`` is made on first use: a layout checked at a
    few token positions never needs it."""

    def __init__(self, data: bytes):
        self._scan(*_layout(data))

    @classmethod
    def read(cls, path: Path, marks: tuple[str, ...] = ()) -> Tokens:
        """The tokens of a file, plain or gzip; Fallback on any error. The tokens equal to each
        word of `marks` are found while tokenizing (see find)."""
        got = _read_raw(path)
        tok = cls.__new__(cls)
        tok._scan(*(got or _layout(read_bytes(path))), marks)
        return tok

    def _scan(self, raw: bytearray, n: int, marks: tuple[str, ...] = ()) -> None:
        """Tokenize `raw`: a separator, the n data bytes, a separator, _PAD zero bytes."""
        self.raw = raw
        self.buf = np.frombuffer(raw, dtype=np.uint8)[1:]  # buf[i] is data[i]
        self.size = n
        self.jit = kernels_for(n)
        if self.jit is not None:
            self.edges, self._found = _tokenize_jit(self.jit, raw, n, marks)
        else:
            self.edges, self._found = _tokenize(raw, n, marks)
        self.start = self.edges[0::2]
        self.end = self.edges[1::2]
        # the 8 bytes from every offset, as one little-endian uint64 (an unaligned, overlapping view)
        self.u64 = np.ndarray(shape=(len(self.buf) - 7,), dtype="<u8", buffer=self.buf, strides=(1,))
        self._length: np.ndarray | None = None
        self._first: np.ndarray | None = None

    @property
    def length(self) -> np.ndarray:
        """Byte length of every token."""
        if self._length is None:
            self._length = self.end - self.start
        return self._length

    @property
    def first(self) -> np.ndarray:
        """First byte of every token."""
        if self._first is None:
            self._first = self.buf[self.start]
        return self._first

    def span(self, sel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(start, length) of the tokens `sel`."""
        s = self.start[sel]
        return s, self.end[sel] - s

    def spans(self, sel: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(start, length), each (len(sel), k), of the k tokens from each of `sel`: one gather of
        2k edges per item (through an overlapping view of fixed-size records: a memcpy each)."""
        if len(sel) and (int(sel.max()) + k > len(self) or int(sel.min()) < 0):
            raise Fallback("a record runs past the last token")
        e = self.edges
        rec = np.ndarray(shape=(max(len(self) - k + 1, 0),), dtype=f"V{2 * k * e.itemsize}", buffer=e,
                         offset=0, strides=(2 * e.itemsize,))
        w = rec[sel].view(e.dtype).reshape(-1, 2 * k)
        s = w[:, 0::2]
        return s, w[:, 1::2] - s

    def text(self, a: int, b: int) -> bytes:
        """The bytes from offset a to b."""
        return self.buf[a:b].tobytes()

    def __len__(self) -> int:
        return len(self.start)

    # ----- classification ----------------------------------------------------------------------
    def equals(self, word: str, sel: np.ndarray | None = None) -> np.ndarray:
        """Bool mask: token == word (over all tokens, or over the token indices `sel`)."""
        if sel is None:
            return self.equals_at(word, self.start, self.length, self.first)
        s, length = self.span(sel)
        return self.equals_at(word, s, length)

    def equals_at(self, word: str, s: np.ndarray, length: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
        """equals() of the tokens starting at `s` with lengths `length` (first bytes `first`)."""
        w = word.encode("ascii")
        out = (length == len(w)) & ((self.buf[s] if first is None else first) == w[0])
        if len(w) > 1:
            cand = np.flatnonzero(out)
            if len(cand):
                c = s[cand]
                ok = np.ones(len(cand), dtype=bool)
                for k in range(0, len(w), 8):  # eight bytes at a time
                    part = w[k : k + 8]
                    key = np.uint64(int.from_bytes(part, "little"))
                    ok &= (self.u64[c + k] & _MASK[len(part)]) == key
                out[cand[~ok]] = False
        return out

    def find(self, word: str, lo: int = 0) -> np.ndarray:
        """Indices (from `lo` on) of the tokens equal to `word`: found while tokenizing when it was
        one of the marks, else its first byte, then the rest."""
        if word in self._found:
            hits = self._found[word]
            return hits[np.searchsorted(hits, lo) :]
        cand = np.flatnonzero(self.first[lo:] == ord(word[0]))
        cand += lo
        return cand[self.equals(word, cand)]

    def codes(self, sel: np.ndarray, table: dict[str, int]) -> np.ndarray:
        """int8 codes of the tokens `sel` (-1 where not in table)."""
        if len(sel) > _BATCH:
            return _batched(lambda part: self.codes(part, table), sel, np.int8)
        return self.codes_at(*self.span(sel), table)

    def codes_at(self, s: np.ndarray, length: np.ndarray, table: dict[str, int]) -> np.ndarray:
        """codes() of the tokens starting at `s` with lengths `length`."""
        if len(s) > _BATCH:
            return _batched_at(lambda a, b: self.codes_at(s[a:b], length[a:b], table), len(s), np.int8)
        if all(len(name) == 1 for name in table):  # one-byte names (I O B): a byte lookup table
            lut = np.full(256, -1, dtype=np.int8)
            for name, code in table.items():
                lut[ord(name)] = code
            out = lut[self.buf[s]]
            out[length != 1] = -1
            return out
        out = np.full(len(s), -1, dtype=np.int8)
        if max(map(len, table)) > 8:
            for name, code in table.items():
                out[self.equals_at(name, s, length)] = code
            return out
        keys = self._words_at(s, length, 1)[:, 0]  # names of up to 8 bytes: one exact key per token
        for name, code in table.items():
            out[keys == np.uint64(int.from_bytes(name.encode("ascii"), "little"))] = code
        out[length > 8] = -1
        return out

    # ----- strings -----------------------------------------------------------------------------
    def strings(self, sel: np.ndarray) -> np.ndarray:
        """Object array of str of the tokens `sel` (one gather, one decode, one split)."""
        return self.strings_at(*self.span(np.asarray(sel, dtype=np.int64)))

    def strings_at(self, s: np.ndarray, length: np.ndarray) -> np.ndarray:
        """strings() of the tokens starting at `s` with lengths `length`."""
        parts = [self.name_text(s[a : a + _BATCH], length[a : a + _BATCH]) for a in range(0, len(s), _BATCH)]
        return names_from_text(parts, len(s))

    def name_text(self, s: np.ndarray, length: np.ndarray) -> bytes:
        """The tokens starting at `s` with lengths `length`, each followed by one '\\n' (see
        names_from_text): through zero-padded words, or byte by byte when one is long."""
        if len(s) == 0:
            return b""
        nw = int(length.max()) // 8 + 1  # room for at least one zero byte after every token
        if nw <= _NAME_WORDS:
            return _compact(self._words_at(s, length, nw), length)
        total = int(length.sum())
        first = np.cumsum(length, dtype=np.int64) - length  # first byte of each token in the ragged array
        r = np.arange(total, dtype=np.int64)
        out = np.full(total + len(s), 10, dtype=np.uint8)  # each token followed by one '\n'
        out[r + np.repeat(np.arange(len(s), dtype=np.int64), length)] = self.buf[r + np.repeat(s - first, length)]
        return out.tobytes()

    def _strings_ragged(self, s: np.ndarray, length: np.ndarray) -> list[str]:
        """The tokens gathered byte by byte, one '\\n' after each, split."""
        return self.name_text(s, length).decode("ascii").split("\n")[:-1] if len(s) else []

    def head(self, k: int) -> list[str]:
        """The first k tokens as a list of str."""
        k = min(k, len(self))
        ends = self.end[:k].tolist()
        return [self.text(s, ends[i]).decode("ascii") for i, s in enumerate(self.start[:k].tolist())]

    # ----- numbers -----------------------------------------------------------------------------
    def floats(self, sel: np.ndarray) -> np.ndarray:
        """float64 of the tokens `sel`, identical to float(); Fallback on a non-number or non-finite."""
        sel = np.asarray(sel, dtype=np.int64)
        if len(sel) > _BATCH:
            return _batched(self.floats, sel, np.float64)
        return self.floats_at(*self.span(sel))

    def floats_at(self, s: np.ndarray, length: np.ndarray) -> np.ndarray:
        """floats() of the tokens starting at `s` with lengths `length`.

        Tokens of up to 8 bytes (nearly all) are their own exact uint64 key: the distinct keys
        (few: coordinates and offsets repeat) are parsed once and broadcast back."""
        if len(s) > _BATCH:
            return _batched_at(lambda a, b: self.floats_at(s[a:b], length[a:b]), len(s), np.float64)
        val = np.empty(len(s))
        if len(s) == 0:
            return val
        if self.jit is not None:
            return self._floats_jit(s, length, val)
        short = length <= 8
        if short.all():
            return _short_floats(self._words_at(s, length, 1)[:, 0])
        si = np.flatnonzero(short)
        if len(si):
            val[si] = _short_floats(self._words_at(s[si], length[si], 1)[:, 0])
        li = np.flatnonzero(~short)
        val[li] = self._floats_ragged(s[li], length[li])
        if not np.isfinite(val).all():
            raise Fallback("a non-finite number")
        return val

    def _floats_jit(self, s: np.ndarray, length: np.ndarray, val: np.ndarray) -> np.ndarray:
        """floats_at() in one compiled pass; float() for the tokens it leaves (NaN in it)."""
        s, length = np.ascontiguousarray(s), np.ascontiguousarray(length)
        if self.jit.floats(self.buf, s, length, val):
            for i in np.flatnonzero(np.isnan(val)).tolist():
                val[i] = _float(self.text(int(s[i]), int(s[i] + length[i])))
            if not np.isfinite(val).all():
                raise Fallback("a non-finite number")
        return val

    def _floats_ragged(self, s: np.ndarray, length: np.ndarray) -> np.ndarray:
        """float64 of tokens of any length, from their digit bytes (float() where not exact)."""
        s, length = s.astype(np.int64), length.astype(np.int64)
        total = int(length.sum())
        tok_first = np.cumsum(length) - length  # first byte of each token in the ragged byte array
        pos = np.arange(total, dtype=np.int64) + np.repeat(s - tok_first, length)
        b = self.buf[pos]
        d = b - np.uint8(48)
        is_dig = d < 10
        is_dot = b == 46
        sign = (b == 45) | (b == 43)
        sign_first = sign[tok_first]
        ndig = np.add.reduceat(is_dig, tok_first, dtype=np.int64)
        ndot = np.add.reduceat(is_dot, tok_first, dtype=np.int64)
        nsign = np.add.reduceat(sign, tok_first, dtype=np.int64)
        fast = (ndig + ndot + sign_first == length) & (ndot <= 1) & (ndig >= 1) & (ndig <= 18) & (nsign == sign_first)
        cum = np.cumsum(is_dig, dtype=np.int64)
        tok_end_cum = cum[tok_first + length - 1]
        after = np.repeat(tok_end_cum, length) - cum  # digits after each byte in its token
        np.minimum(after, 18, out=after)
        mant = np.add.reduceat(np.where(is_dig, d.astype(np.int64) * _P10_INT[after], 0), tok_first)
        frac = np.add.reduceat(np.where(is_dot, after, 0), tok_first)
        fast &= (mant >= 0) & (mant < 2**53)  # exact mantissa, exact power of ten: correctly rounded
        np.minimum(frac, 22, out=frac)
        val = mant.astype(np.float64) / _P10_FLOAT[frac]
        val = np.where(b[tok_first] == 45, -val, val)
        slow = np.flatnonzero(~fast)
        if len(slow):
            for i, t in zip(slow.tolist(), self._strings_ragged(s[slow], length[slow]), strict=True):
                val[i] = _float(t)
        return val

    # ----- names -------------------------------------------------------------------------------
    def words(self, sel: np.ndarray, nw: int | None = None) -> np.ndarray:
        """(len(sel), nw) uint64: each token's bytes zero-padded to nw 8-byte words (longer
        tokens cut to their first nw * 8 bytes)."""
        s, length = self.span(np.asarray(sel, dtype=np.int64))
        if nw is None:
            nw = max(1, (int(length.max()) + 7) // 8 if len(s) else 1)
        return self._words_at(s, length, nw)

    def _words_at(self, s: np.ndarray, length: np.ndarray, nw: int) -> np.ndarray:
        """words() of the tokens starting at `s` with lengths `length`."""
        if nw * 8 + 8 > _PAD:
            raise Fallback("a name too long for the padded words")
        if nw == 1:
            return (self.u64[s] & _MASK[np.minimum(length, 8)])[:, None]
        out = np.empty((len(s), nw), dtype=np.uint64)
        for j in range(nw):
            rem = np.minimum(np.maximum(length - 8 * j, 0), 8)
            out[:, j] = self.u64[s + 8 * j] & _MASK[rem]
        return out


def _tokenize(raw: bytearray, n: int, marks: tuple[str, ...] = ()) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(edges, found): every token's start and end offset in the data (raw[1 : n + 1]),
    interleaved, and the indices of the tokens equal to each of `marks`; chunk by chunk, each
    from one separator to a line break (whole tokens, in cache while they are looked at).
    Fallback on a byte the fast path leaves alone."""
    dtype = np.int32 if n + _PAD < 2**31 - 1 else np.int64
    edges = np.empty(n + 2, dtype=dtype)  # an upper bound: only the pages used are ever touched
    found: dict[str, list[np.ndarray]] = {m: [] for m in marks}
    rbuf = np.frombuffer(raw, dtype=np.uint8)
    u64 = np.ndarray(shape=(len(raw) - 8,), dtype="<u8", buffer=raw, offset=1, strides=(1,))
    k = a = 0
    while a <= n:
        b = raw.find(b"\n", min(a + _CHUNK, n + 1), n + 2)  # raw[n + 1] is one
        cls = raw[a : b + 1].translate(_CLASS)
        if b"\x02" in cls:
            raise Fallback("a control byte or a non-ASCII byte")
        c = np.frombuffer(cls, dtype=np.int8)
        j = np.flatnonzero(c[1:] != c[:-1])  # a change between raw[a + j] and raw[a + j + 1]:
        e = edges[k : k + len(j)]  # a token starting or ending at data offset a + j
        np.add(j, a, out=e, casting="unsafe")
        if marks:
            _mark_chunk(found, rbuf[a + 1 : b + 1], c, e, u64, a, k // 2)
        k += len(j)
        a = b + (b == n + 1)
    out = {m: np.concatenate(v) if v else np.zeros(0, dtype=np.int64) for m, v in found.items()}
    return edges[:k], out


def _tokenize_jit(jit, raw: bytearray, n: int, marks: tuple[str, ...]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """_tokenize in one compiled pass (the marks' hits written as the tokens end)."""
    edges = np.empty(n + 2, dtype=np.int32 if n + _PAD < 2**31 - 1 else np.int64)
    words = [m.encode("ascii") for m in marks]
    mark = np.zeros((len(words), max(map(len, words), default=1)), dtype=np.uint8)
    for i, w in enumerate(words):
        mark[i, : len(w)] = np.frombuffer(w, dtype=np.uint8)
    mark_len = np.array([len(w) for w in words], dtype=np.int64)
    cap = (n + 1) // (int(mark_len.min()) + 1) + 1 if len(words) else 1  # a hit: a token, a separator
    hits = np.empty((len(words), cap), dtype=np.int64)
    nhits = np.zeros(len(words), dtype=np.int64)
    lead = np.zeros(256, dtype=np.bool_)
    lead[[w[0] for w in words]] = True
    k = jit.tokenize(np.frombuffer(raw, dtype=np.uint8), n, lead, edges, mark, mark_len, hits, nhits)
    if k < 0:
        raise Fallback("a control byte or a non-ASCII byte")
    return edges[:k], {m: hits[i, : nhits[i]].copy() for i, m in enumerate(marks)}


def _mark_chunk(found: dict[str, list[np.ndarray]], chunk: np.ndarray, c: np.ndarray, e: np.ndarray,
                u64: np.ndarray, a: int, t0: int) -> None:
    """Append to found[word] the indices of the chunk's tokens equal to each word: the tokens
    starting with its first byte (chunk: the data bytes from offset a, c their classes from one
    byte before, e the chunk's edges, t0 the index of its first token), then the whole word."""
    starts = None
    for lead in sorted({m[0] for m in found}):
        pos = np.flatnonzero((chunk == ord(lead)) & (c[:-1] == 0))  # a token starts at data offset a + pos
        if len(pos) == 0:
            continue
        pos += a
        if starts is None:
            starts = np.ascontiguousarray(e[0::2])
        idx = np.searchsorted(starts, pos)
        length = e[2 * idx + 1] - pos
        for word in (m for m in found if m[0] == lead):
            found[word].append(idx[_is_word(u64, pos, length, word)] + t0)


def _is_word(u64: np.ndarray, s: np.ndarray, length: np.ndarray, word: str) -> np.ndarray:
    """Bool mask: the tokens at data offsets `s` with lengths `length` equal `word`."""
    w = word.encode("ascii")
    ok = length == len(w)
    for j in range(0, len(w), 8):  # eight bytes at a time
        part = w[j : j + 8]
        ok &= (u64[s + j] & _MASK[len(part)]) == np.uint64(int.from_bytes(part, "little"))
    return ok


def _batched(fn, sel: np.ndarray, dtype) -> np.ndarray:
    """fn over slices of `sel`: temporaries small enough for the allocator to reuse (a fresh
    page costs more than the arithmetic on it)."""
    out = np.empty(len(sel), dtype=dtype)
    for a in range(0, len(sel), _BATCH):
        out[a : a + _BATCH] = fn(sel[a : a + _BATCH])
    return out


def _compact(words: np.ndarray, length: np.ndarray) -> bytes:
    """The names in zero-padded words (`length` bytes each, a zero byte after each), each followed
    by one '\\n': a '\\n' put in the first zero byte, the zeros dropped."""
    w = words.astype("<u8")  # a copy, little-endian
    w[np.arange(len(w)), length >> 3] |= _NEWLINE_AT[length & 7]
    return w.tobytes().translate(None, b"\0")


def _split_padded(words: np.ndarray, length: np.ndarray) -> list[str]:
    """The names in zero-padded words (see _compact), a batch at a time, one decode, one split."""
    parts = [_compact(words[a : a + _BATCH], length[a : a + _BATCH]) for a in range(0, len(words), _BATCH)]
    return b"".join(parts).decode("ascii").split()


def names_from_text(parts: list[bytes], n: int) -> np.ndarray:
    """An object array of the n names in the texts `parts` (each name followed by one '\\n',
    names hold no whitespace: ASCII token bytes only)."""
    return _object_array(b"".join(parts).decode("ascii").split(), n)


def _object_array(parts: list[str], n: int) -> np.ndarray:
    """An object array of the n str in `parts` (Fallback when there are not n)."""
    if len(parts) != n:
        raise Fallback("a name that splits into another number of names")
    out = np.empty(n, dtype=object)
    out[:] = parts
    return out


def _batched_at(fn, n: int, dtype) -> np.ndarray:
    """fn(a, b) over the slices a:b of n items, _BATCH at a time, into one array."""
    out = np.empty(n, dtype=dtype)
    for a in range(0, n, _BATCH):
        out[a : a + _BATCH] = fn(a, min(n, a + _BATCH))
    return out


def _float(t) -> float:
    try:
        return float(t)
    except ValueError:
        raise Fallback(f"a non-number {t!r}") from None


def _short_floats(keys: np.ndarray) -> np.ndarray:
    """float64 of tokens of up to 8 bytes given as keys: each distinct key parsed once."""
    import pandas as pd

    codes, uniq = pd.factorize(keys, sort=False)
    val = _parse_keys(np.asarray(uniq, dtype=np.uint64))
    if not np.isfinite(val).all():
        raise Fallback("a non-finite number")
    return val[codes]


def _parse_keys(keys: np.ndarray) -> np.ndarray:
    """float64 of tokens of up to 8 bytes given as zero-padded little-endian uint64 keys."""
    b = keys.astype("<u8").view(np.uint8).reshape(-1, 8)
    mant = np.zeros(len(keys), dtype=np.int64)
    frac = np.zeros(len(keys), dtype=np.int64)
    ndig = np.zeros(len(keys), dtype=np.int64)
    seen_dot = np.zeros(len(keys), dtype=bool)
    ok = np.ones(len(keys), dtype=bool)
    c0 = b[:, 0]
    signed = (c0 == 45) | (c0 == 43)
    for k in range(8):
        c = b[:, k]
        active = c != 0
        d = c - np.uint8(48)
        isd = d < 10
        isdot = c == 46
        ok &= ~active | isd | isdot | (signed if k == 0 else False)
        ok &= ~(isdot & seen_dot)
        mant = np.where(isd, mant * 10 + d, mant)
        frac += isd & seen_dot
        ndig += isd
        seen_dot |= isdot
    ok &= ndig >= 1  # at most 8 digits: the mantissa is exact, and so is the power of ten
    val = mant.astype(np.float64) / _P10_FLOAT[frac]
    val = np.where(c0 == 45, -val, val)
    for i in np.flatnonzero(~ok).tolist():
        val[i] = _float(b[i].tobytes().rstrip(b"\0"))
    return val


def _digits(keys: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ok, value) for one-word names: ok where a name is one non-digit byte and a canonical
    decimal of 1 to 7 digits (no leading zero), value its number as uint64 (meaningless where not
    ok). SWAR: the digits moved to the top of the word behind '0' bytes, checked eight at a time,
    then summed pairwise by three multiplications."""
    n15 = length & 15
    x = ((keys >> np.uint64(8)) << _DIGIT_SHIFT[n15]) | _ZERO_FILL[n15]
    ok = ((x + _SWAR_GE0) & _HIGH) == _HIGH  # every byte >= '0'
    ok &= ((x + _SWAR_LE9) & _HIGH) == 0  # every byte <= '9'
    ok &= (length - 2).astype(np.uint32) < 7  # 2 to 8 bytes
    ok &= ((keys & np.uint64(0xFF)) - np.uint64(48)) >= 10  # a first byte that is no digit
    ok &= (((keys >> np.uint64(8)) & np.uint64(0xFF)) != 48) | (length == 2)  # no leading zero
    x &= _LOW_NIBBLES
    x = ((x * np.uint64(2561)) >> np.uint64(8)) & np.uint64(0x00FF00FF00FF00FF)
    x = ((x * np.uint64(6553601)) >> np.uint64(16)) & np.uint64(0x0000FFFF0000FFFF)
    return ok, (x * np.uint64(42949672960001)) >> np.uint64(32)


def _numbered(keys: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ok, number) for one-word names (see _digits); number is int64, 0 where not ok."""
    if len(keys) > _BATCH:
        ok = np.empty(len(keys), dtype=bool)
        num = np.empty(len(keys), dtype=np.int64)
        for a in range(0, len(keys), _BATCH):
            ok[a : a + _BATCH], num[a : a + _BATCH] = _numbered(keys[a : a + _BATCH], length[a : a + _BATCH])
        return ok, num
    ok, value = _digits(keys.astype(np.uint64, copy=False), length)
    num = value.astype(np.int64)
    num[~ok] = 0
    return ok, num


def _dense_table(keys: np.ndarray, length: np.ndarray):
    """(base, size, slot_index) when every name is a letter + a number and the numbers of each
    letter are dense enough; None otherwise; Fallback on a duplicate name. The numbers of letter c
    take slots base[c] to base[c] + size[c] - 1 and one more slot holding -1 (slot 0 holds -1 for
    the letters no name starts with)."""
    ok, num = _numbered(keys, length)
    if not ok.all():
        return None
    letter = (keys & np.uint64(0xFF)).astype(np.intp)
    size = np.zeros(256, dtype=np.int64)
    np.maximum.at(size, letter, num + 1)
    if int(size.sum()) > 4 * len(keys) + 64:
        return None
    used = size > 0
    base = np.zeros(256, dtype=np.int64)
    base[used] = 1 + np.cumsum(size[used] + 1) - (size[used] + 1)
    slot_index = np.full(1 + int((size[used] + 1).sum()), -1, dtype=np.int32 if len(keys) < 2**31 else np.int64)
    slot_index[base[letter] + num] = np.arange(len(keys), dtype=np.int64)
    if np.count_nonzero(slot_index >= 0) != len(keys):
        raise Fallback("a duplicate name")
    return base.astype(np.uint64), size.astype(np.uint64), slot_index


def _dense_table_jit(jit, buf: np.ndarray, s: np.ndarray, length: np.ndarray):
    """_dense_table of the names at `s` (lengths `length`, each of up to 8 bytes), compiled."""
    num = np.empty(len(s), dtype=np.int64)
    size = np.zeros(256, dtype=np.int64)
    if not jit.dense_sizes(buf, s, length, num, size) or int(size.sum()) > 4 * len(s) + 64:
        return None
    used = size > 0
    base = np.zeros(256, dtype=np.int64)
    base[used] = 1 + np.cumsum(size[used] + 1) - (size[used] + 1)
    slot_index = np.full(1 + int((size[used] + 1).sum()), -1, dtype=np.int32 if len(s) < 2**31 else np.int64)
    if not jit.dense_fill(buf, s, num, base, slot_index):
        raise Fallback("a duplicate name")
    return base.astype(np.uint64), size.astype(np.uint64), slot_index


def word_hash(words: np.ndarray) -> np.ndarray:
    """A 64-bit hash of each row of `words` (exact when one word)."""
    h = words[:, 0].copy()
    for j in range(1, words.shape[1]):
        h = h * _MIX + words[:, j]
    return h


class NameTable:
    """Exact name -> index lookup: a hash of each name's words in a pandas uint64 index, then a
    word-by-word check of every match."""

    def __init__(self, tok: Tokens, sel: np.ndarray):
        self._build(tok, *tok.span(np.asarray(sel, dtype=np.int64)))

    @classmethod
    def from_spans(cls, tok: Tokens, s: np.ndarray, length: np.ndarray) -> NameTable:
        """The table of the tokens of `tok` starting at `s` with lengths `length`."""
        table = cls.__new__(cls)
        table._build(tok, s, length)
        return table

    def _build(self, tok: Tokens, s: np.ndarray, length: np.ndarray) -> None:
        import pandas as pd

        nw = max(1, (int(length.max()) + 7) // 8 if len(s) else 1)
        self.words = np.empty((len(s), nw), dtype=np.uint64)
        if tok.jit is not None and nw * 8 + 8 <= _PAD:
            tok.jit.words(tok.buf, s, length, self.words)
        else:
            for a in range(0, len(s), _BATCH):
                self.words[a : a + _BATCH] = tok._words_at(s[a : a + _BATCH], length[a : a + _BATCH], nw)
        self.dense = None  # when every name is a letter + a number (o123, c7, p12): (base, size, map)
        if nw == 1 and len(s):
            if tok.jit is not None:
                self.dense = _dense_table_jit(tok.jit, tok.buf, s, length)
            else:
                self.dense = _dense_table(self.words[:, 0], length)
            if self.dense is not None:
                base, size, _ = self.dense
                self.dense_i64 = (base.astype(np.int64), size.astype(np.int64))  # for the kernels
                return
        self.index = pd.Index(word_hash(self.words))
        if not self.index.is_unique:
            raise Fallback("a duplicate name or a hash collision")

    def __len__(self) -> int:
        return len(self.words)

    def strings(self, tok: Tokens, s: np.ndarray, length: np.ndarray) -> np.ndarray:
        """The names as an object array of str (`s`, `length`: the spans the table was made of):
        from the table's own words when each name leaves a zero byte in them."""
        if len(s) == 0 or int(length.max()) >= 8 * self.words.shape[1]:
            return tok.strings_at(s, length)
        return _object_array(_split_padded(self.words, length), len(s))

    @classmethod
    def from_names(cls, names: np.ndarray) -> NameTable:
        """The table of names already in memory (Fallback where one holds whitespace or non-ASCII)."""
        try:
            data = "\n".join(names.tolist()).encode("ascii")
        except (UnicodeEncodeError, TypeError):
            raise Fallback("a name that is not ASCII text") from None
        if b"#" in data:
            raise Fallback("a name holding '#'")
        tok = Tokens(data)
        if len(tok) != len(names):
            raise Fallback("a name holding whitespace")
        return cls(tok, np.arange(len(tok)))

    def lookup(self, tok: Tokens, sel: np.ndarray) -> np.ndarray:
        """Indices of the tokens `sel` of `tok` (-1 where unknown)."""
        if len(sel) > _BATCH:
            return _batched(lambda part: self.lookup(tok, part), sel, np.int64)
        return self.lookup_at(tok, *tok.span(np.asarray(sel, dtype=np.int64)))

    def lookup_at(self, tok: Tokens, s: np.ndarray, length: np.ndarray) -> np.ndarray:
        """lookup() of the tokens of `tok` starting at `s` with lengths `length`."""
        if len(s) > _BATCH:
            return _batched_at(lambda a, b: self.lookup_at(tok, s[a:b], length[a:b]), len(s), np.int64)
        nw = self.words.shape[1]
        if len(s) == 0 or len(self) == 0:
            return np.full(len(s), -1, dtype=np.int64)
        if self.dense is not None and tok.jit is not None:
            out = np.empty(len(s), dtype=np.int64)
            tok.jit.dense_lookups(tok.buf, s, length, *self.dense_i64, self.dense[2], out)
            return out
        w = tok._words_at(s, length, nw)
        if self.dense is not None:
            return self._lookup_dense(w[:, 0], length)
        idx = np.asarray(self.index.get_indexer(word_hash(w)), dtype=np.int64)
        idx[length > nw * 8] = -1  # longer than every name
        if nw > 1:  # one word is its own exact key; several: check every word
            hit = np.flatnonzero(idx >= 0)
            idx[hit[~(self.words[idx[hit]] == w[hit]).all(axis=1)]] = -1
        return idx

    def _lookup_dense(self, keys: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Names like o123: the slot of (first byte, number) where the token is such a name."""
        base, size, slot_index = self.dense
        ok, num = _digits(keys, length)
        letter = keys & np.uint64(0xFF)
        idx = slot_index[base[letter] + np.minimum(num, size[letter])]
        return np.where(ok, idx, -1).astype(np.int64, copy=False)

    def same_order(self, tok: Tokens, sel: np.ndarray) -> bool:
        """Whether the tokens `sel` are exactly the table's names in table order."""
        return self.same_order_at(tok, *tok.span(np.asarray(sel, dtype=np.int64)))

    def same_order_at(self, tok: Tokens, s: np.ndarray, length: np.ndarray) -> bool:
        """same_order() of the tokens of `tok` starting at `s` with lengths `length`."""
        if len(s) != len(self):
            return False
        nw = self.words.shape[1]
        if len(s) and int(length.max()) > nw * 8:
            return False
        if tok.jit is not None:
            return bool(tok.jit.same_words(tok.buf, s, length, self.words))
        for a in range(0, len(s), _BATCH):
            b = a + _BATCH
            if not (tok._words_at(s[a:b], length[a:b], nw) == self.words[a:b]).all():
                return False
        return True
