"""Byte-level vectorised tokenizer for Bookshelf files: no Python object per token.

A file's bytes become one numpy uint8 array; tokens are (start, end) offsets found from the
whitespace mask. Numbers are parsed from the digit bytes (exact where Clinger's fast path is
exact, ``float()`` for the few other tokens); names are compared as zero-padded 8-byte words
(a hash to search, then an exact word-by-word check). Only the names a design keeps (node and
net names) ever become Python strings.

Anything outside what this path handles (non-ASCII bytes, control characters, an error of any
kind) raises :class:`Fallback`: the reference reader then reads the file and locates the error.
"""

from __future__ import annotations

import gzip
import re
from pathlib import Path

import numpy as np


class Fallback(Exception):
    """The fast path declines this file: use the reference (str.split) reader."""


# byte classes: 0 whitespace that str.split() and splitlines() agree on, 1 token byte,
# 2 anything the fast path leaves to the reference reader (other control bytes, non-ASCII)
_CLASS = bytes(0 if b in (9, 10, 13, 32) else 2 if (b < 32 or b >= 127) else 1 for b in range(256))
_COMMENT = re.compile(rb"#[^\n]*")
_CHUNK = 1 << 22  # bytes per tokenizing chunk
_BATCH = 1 << 20  # tokens per batch of number parsing / name lookup
_PAD = 264  # zero bytes after the data, so that fixed-width gathers never run off the end
_P10_INT = 10 ** np.arange(19, dtype=np.int64)
_P10_FLOAT = np.array([10.0**k for k in range(23)])  # exact: 10**22 is the largest exact power
_MIX = np.uint64(0x9E3779B97F4A7C15)
_MASK = np.array([(1 << (8 * k)) - 1 for k in range(8)] + [2**64 - 1], dtype=np.uint64)  # low k bytes


def read_bytes(path: Path) -> bytes:
    """The file's bytes, plain or gzip (as ``read_text``, without decoding); Fallback on any error."""
    try:
        raw = Path(path).read_bytes()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
    except (OSError, EOFError):
        raise Fallback from None
    return raw


class Tokens:
    """The whitespace-separated tokens of a file's bytes, comments removed."""

    def __init__(self, data: bytes):
        if b"#" in data:
            data = _COMMENT.sub(b"", data)
        starts, lengths = [], []
        a = 0
        while a < len(data):  # chunks that end at a line break: small temporaries, whole tokens
            b = data.find(b"\n", a + _CHUNK)
            b = len(data) if b < 0 else b
            cls = data[a:b].translate(_CLASS)
            if b"\x02" in cls:
                raise Fallback
            c = np.frombuffer(cls, dtype=np.int8)
            edges = np.flatnonzero(c[1:] != c[:-1])
            edges += 1
            if c[0]:
                edges = np.concatenate([[0], edges])
            if c[-1]:
                edges = np.append(edges, len(c))
            starts.append(edges[0::2] + a)
            lengths.append((edges[1::2] - edges[0::2]).astype(np.int32))
            a = b
        self.start = np.concatenate(starts) if starts else np.zeros(0, np.int64)
        self.length = np.concatenate(lengths) if lengths else np.zeros(0, np.int32)
        del starts, lengths
        self.buf = np.frombuffer(data + bytes(_PAD), dtype=np.uint8)
        self.size = len(data)
        # the 8 bytes from every offset, as one little-endian uint64 (an unaligned, overlapping view)
        self.u64 = np.ndarray(shape=(len(self.buf) - 7,), dtype="<u8", buffer=self.buf, strides=(1,))
        self.first = self.buf[self.start]

    @property
    def end(self) -> np.ndarray:
        return self.start + self.length

    def text(self, a: int, b: int) -> bytes:
        """The bytes from offset a to b."""
        return self.buf[a:b].tobytes()

    def __len__(self) -> int:
        return len(self.start)

    # ----- classification ----------------------------------------------------------------------
    def equals(self, word: str, sel: np.ndarray | None = None) -> np.ndarray:
        """Bool mask: token == word (over all tokens, or over the token indices `sel`)."""
        w = word.encode("ascii")
        if sel is None:
            length, first, start = self.length, self.first, self.start
        else:
            length, first, start = self.length[sel], self.first[sel], self.start[sel]
        out = (length == len(w)) & (first == w[0])
        cand = np.flatnonzero(out)
        if len(cand) and len(w) > 1:
            s = start[cand]
            ok = np.ones(len(cand), dtype=bool)
            for k in range(1, len(w)):
                ok &= self.buf[s + k] == w[k]
            out[cand[~ok]] = False
        return out

    def codes(self, sel: np.ndarray, table: dict[str, int]) -> np.ndarray:
        """int8 codes of the tokens `sel` (-1 where not in table)."""
        if len(sel) > _BATCH:
            return _batched(lambda part: self.codes(part, table), sel, np.int8)
        out = np.full(len(sel), -1, dtype=np.int8)
        if max(map(len, table)) > 8:
            for name, code in table.items():
                out[self.equals(name, sel)] = code
            return out
        keys = self.words(sel, 1)[:, 0]  # names of up to 8 bytes: one exact key per token
        for name, code in table.items():
            out[keys == np.uint64(int.from_bytes(name.encode("ascii"), "little"))] = code
        out[self.length[sel] > 8] = -1
        return out

    # ----- strings -----------------------------------------------------------------------------
    def strings(self, sel: np.ndarray) -> np.ndarray:
        """Object array of str of the tokens `sel` (one gather, one decode, one split)."""
        sel = np.asarray(sel, dtype=np.int64)
        if len(sel) == 0:
            return np.zeros(0, dtype=object)
        s, length = self.start[sel], self.length[sel]
        total = int(length.sum())
        first = np.cumsum(length) - length  # first byte of each token in the ragged byte array
        r = np.arange(total, dtype=np.int64)
        out = np.full(total + len(s), 10, dtype=np.uint8)  # each token followed by one '\n'
        out[r + np.repeat(np.arange(len(s), dtype=np.int64), length)] = self.buf[r + np.repeat(s - first, length)]
        parts = out[:-1].tobytes().decode("ascii").split("\n")
        return np.fromiter(parts, dtype=object, count=len(sel))

    def head(self, k: int) -> list[str]:
        """The first k tokens as a list of str."""
        k = min(k, len(self))
        ends = (self.start[:k] + self.length[:k]).tolist()
        return [self.text(s, ends[i]).decode("ascii") for i, s in enumerate(self.start[:k].tolist())]

    # ----- numbers -----------------------------------------------------------------------------
    def floats(self, sel: np.ndarray) -> np.ndarray:
        """float64 of the tokens `sel`, identical to float(); Fallback on a non-number or non-finite.

        Tokens of up to 8 bytes (nearly all) are their own exact uint64 key: the distinct keys
        (few: coordinates and offsets repeat) are parsed once and broadcast back."""
        import pandas as pd

        sel = np.asarray(sel, dtype=np.int64)
        if len(sel) > _BATCH:
            return _batched(self.floats, sel, np.float64)
        val = np.empty(len(sel))
        if len(sel) == 0:
            return val
        length = self.length[sel]
        short = length <= 8
        if short.all():
            keys = self.words(sel, 1)[:, 0]
            codes, uniq = pd.factorize(keys, sort=False)
            val[:] = _parse_keys(np.asarray(uniq, dtype=np.uint64))[codes]
        else:
            si = np.flatnonzero(short)
            if len(si):
                codes, uniq = pd.factorize(self.words(sel[si], 1)[:, 0], sort=False)
                val[si] = _parse_keys(np.asarray(uniq, dtype=np.uint64))[codes]
            li = np.flatnonzero(~short)
            val[li] = self._floats_ragged(sel[li])
        if not np.isfinite(val).all():
            raise Fallback
        return val

    def _floats_ragged(self, sel: np.ndarray) -> np.ndarray:
        """float64 of tokens of any length, from their digit bytes (float() where not exact)."""
        s, length = self.start[sel], self.length[sel]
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
        for i, t in zip(slow.tolist(), self.strings(sel[slow]).tolist(), strict=True):
            val[i] = _float(t)
        return val

    # ----- names -------------------------------------------------------------------------------
    def words(self, sel: np.ndarray, nw: int | None = None) -> np.ndarray:
        """(len(sel), nw) uint64: each token's bytes zero-padded to nw 8-byte words (longer
        tokens cut to their first nw * 8 bytes)."""
        sel = np.asarray(sel, dtype=np.int64)
        s, length = self.start[sel], self.length[sel]
        if nw is None:
            nw = max(1, (int(length.max()) + 7) // 8 if len(sel) else 1)
        if nw * 8 + 8 > _PAD:
            raise Fallback
        if nw == 1:
            return (self.u64[s] & _MASK[np.minimum(length, 8)])[:, None]
        out = np.empty((len(sel), nw), dtype=np.uint64)
        for j in range(nw):
            rem = np.minimum(np.maximum(length - 8 * j, 0), 8)
            out[:, j] = self.u64[s + 8 * j] & _MASK[rem]
        return out


def _batched(fn, sel: np.ndarray, dtype) -> np.ndarray:
    """fn over slices of `sel`: temporaries small enough for the allocator to reuse (a fresh
    page costs more than the arithmetic on it)."""
    out = np.empty(len(sel), dtype=dtype)
    for a in range(0, len(sel), _BATCH):
        out[a : a + _BATCH] = fn(sel[a : a + _BATCH])
    return out


def _float(t) -> float:
    try:
        return float(t)
    except ValueError:
        raise Fallback from None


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


def _numbered(keys: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ok, number) for one-word names: ok where a name is one non-digit byte and a canonical
    decimal (no leading zero); number its value (0 where not ok)."""
    b = keys.astype("<u8", copy=False).view(np.uint8).reshape(-1, 8)
    ok = ((b[:, 0] - np.uint8(48)) >= 10) & (length >= 2) & (length <= 8) & ((b[:, 1] != 48) | (length == 2))
    num = np.zeros(len(keys), dtype=np.int64)
    for k in range(1, int(min(8, length.max())) if len(keys) else 1):
        active = length > k
        d = b[:, k] - np.uint8(48)
        ok &= ~active | (d < 10)
        num = np.where(active, num * 10 + d, num)
    num[~ok] = 0
    return ok, num


def _dense_table(keys: np.ndarray, length: np.ndarray):
    """(base, size, number_to_index) when every name is a letter + a number and the numbers of
    each letter are dense enough; None otherwise; Fallback on a duplicate name."""
    ok, num = _numbered(keys, length)
    if not ok.all():
        return None
    letter = (keys & np.uint64(0xFF)).astype(np.intp)
    size = np.zeros(256, dtype=np.int64)
    np.maximum.at(size, letter, num + 1)
    if int(size.sum()) > 4 * len(keys) + 64:
        return None
    base = np.concatenate([[0], np.cumsum(size)[:-1]])
    number_to_index = np.full(int(size.sum()), -1, dtype=np.int64)
    number_to_index[base[letter] + num] = np.arange(len(keys), dtype=np.int64)
    if np.count_nonzero(number_to_index >= 0) != len(keys):
        raise Fallback  # a duplicate name: the reference reports it
    return base, size, number_to_index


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
        import pandas as pd

        self.words = tok.words(sel)
        self.dense = None  # when every name is a letter + a number (o123, c7, p12): (base, size, map)
        if self.words.shape[1] == 1 and len(sel):
            self.dense = _dense_table(self.words[:, 0], tok.length[sel])
            if self.dense is not None:
                return
        self.index = pd.Index(word_hash(self.words))
        if not self.index.is_unique:
            raise Fallback  # a duplicate name (an error the reference reports) or a hash collision

    def __len__(self) -> int:
        return len(self.words)

    @classmethod
    def from_names(cls, names: np.ndarray) -> NameTable:
        """The table of names already in memory (Fallback where one holds whitespace or non-ASCII)."""
        try:
            data = "\n".join(names.tolist()).encode("ascii")
        except (UnicodeEncodeError, TypeError):
            raise Fallback from None
        if b"#" in data:
            raise Fallback
        tok = Tokens(data)
        if len(tok) != len(names):
            raise Fallback
        return cls(tok, np.arange(len(tok)))

    def lookup(self, tok: Tokens, sel: np.ndarray) -> np.ndarray:
        """Indices of the tokens `sel` of `tok` (-1 where unknown)."""
        if len(sel) > _BATCH:
            return _batched(lambda part: self.lookup(tok, part), sel, np.int64)
        nw = self.words.shape[1]
        if len(sel) == 0 or len(self) == 0:
            return np.full(len(sel), -1, dtype=np.int64)
        w = tok.words(sel, nw)
        if self.dense is not None:  # names like o123: (letter, number) is the key, no hashing
            base, size, number_to_index = self.dense
            ok, num = _numbered(w[:, 0], tok.length[sel])
            letter = (w[:, 0] & np.uint64(0xFF)).astype(np.intp)
            ok &= num < size[letter]
            idx = np.full(len(sel), -1, dtype=np.int64)
            idx[ok] = number_to_index[base[letter[ok]] + num[ok]]
            return idx
        idx = np.asarray(self.index.get_indexer(word_hash(w)), dtype=np.int64)
        idx[tok.length[sel] > nw * 8] = -1  # longer than every name
        if nw > 1:  # one word is its own exact key; several: check every word
            hit = np.flatnonzero(idx >= 0)
            idx[hit[~(self.words[idx[hit]] == w[hit]).all(axis=1)]] = -1
        return idx

    def same_order(self, tok: Tokens, sel: np.ndarray) -> bool:
        """Whether the tokens `sel` are exactly the table's names in table order."""
        if len(sel) != len(self):
            return False
        nw = self.words.shape[1]
        if len(sel) and int(tok.length[sel].max()) > nw * 8:
            return False
        return bool((tok.words(sel, nw) == self.words).all())
