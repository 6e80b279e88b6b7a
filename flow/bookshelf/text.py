"""Low-level helpers shared by the Bookshelf parsers and writer: file access, tokens, numbers."""

from __future__ import annotations

import gzip
import os
import re
import tempfile
import zlib
from pathlib import Path

import numpy as np

from flow.design import Placement
from flow.errors import BookshelfError

_COMMENT = re.compile(r"#[^\n]*")
TERMINAL_TOKENS = ("terminal", "terminal_NI")  # a .nodes line's flags
FIXED_TOKENS = ("/FIXED", "/FIXED_NI")  # a .pl line's flags
EXTENSIONS = ("nodes", "nets", "wts", "pl", "scl")  # the files an .aux names


def read_text(path: Path) -> str:
    """The file's text, plain or gzip (by suffix or magic bytes)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise BookshelfError(path, "file not found") from None
    except OSError as exc:
        raise BookshelfError(path, f"cannot read: {exc}") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError, zlib.error) as exc:
            raise BookshelfError(path, f"corrupt gzip: {exc}") from None
    return raw.decode("utf-8", errors="replace")


def strip_comments(text: str) -> str:
    """Remove `#` comments, keeping line structure."""
    return _COMMENT.sub("", text) if "#" in text else text


def resolve_file(base: Path, name: str) -> Path | None:
    """The file `name` next to `base`, or its `.gz` twin; None if neither exists."""
    p = base / name
    if p.exists():
        return p
    if p.with_name(p.name + ".gz").exists():
        return p.with_name(p.name + ".gz")
    if p.suffix == ".gz" and p.with_suffix("").exists():
        return p.with_suffix("")
    return None


def header(path: Path, tokens: list[str], kind: str, keys: tuple[str, ...]) -> tuple[dict[str, int], int]:
    """Check `UCLA <kind> 1.0` and read `Key : value` counts; returns (counts, index of body)."""
    if len(tokens) < 3 or tokens[0] != "UCLA" or tokens[1].lower() != kind:
        raise BookshelfError(path, f"not a Bookshelf .{kind} file (expected 'UCLA {kind} 1.0')", 1)
    counts: dict[str, int] = {}
    i = 3
    lower = {k.lower(): k for k in keys}
    while i + 2 < len(tokens) and tokens[i].lower() in lower and tokens[i + 1] == ":":
        key = lower[tokens[i].lower()]
        try:
            counts[key] = int(tokens[i + 2])
        except ValueError:
            raise BookshelfError(
                path, f"{key} is not an integer: {tokens[i + 2]!r}", line_of_token(path, key)
            ) from None
        i += 3
    return counts, i


def line_of_token(path: Path, needle: str) -> int | None:
    """1-based line of the first occurrence of `needle` in the file (for error messages)."""
    try:
        for n, line in enumerate(read_text(path).splitlines(), 1):
            if needle in line.split("#", 1)[0].split():
                return n
    except BookshelfError:
        return None
    return None


def to_float(path: Path, values: np.ndarray, what: str) -> np.ndarray:
    """Vectorised float conversion of an object array of str; a bad field names its line."""
    try:
        out = _parse_floats(values)
    except (ValueError, TypeError):
        bad = next((v for v in values if not _is_number(v)), None)
        if bad is not None:
            raise BookshelfError(path, f"non-numeric {what}: {bad!r}", line_of_token(path, bad)) from None
        out = values.astype(np.float64)  # e.g. 'nan' that pandas' strict parser refused
    if not np.isfinite(out).all():
        bad = values[~np.isfinite(out)][0]
        raise BookshelfError(path, f"non-finite {what}: {bad!r}", line_of_token(path, bad))
    return out


def _parse_floats(values: np.ndarray) -> np.ndarray:
    """float64 of str tokens through pandas' C parser (about 2x numpy's per-object cast)."""
    if len(values) < 10_000:
        return values.astype(np.float64)
    import io

    import pandas as pd

    text = "\n".join(values.tolist())
    col = pd.read_csv(io.StringIO(text), header=None, sep="\x01", dtype=np.float64, engine="c", na_filter=False)
    out = col[0].to_numpy()
    if len(out) != len(values):
        raise ValueError("field count changed while parsing")
    return out


def to_int(path: Path, values: np.ndarray, what: str) -> np.ndarray:
    f = to_float(path, values, what)
    if (f != np.round(f)).any():
        bad = values[f != np.round(f)][0]
        raise BookshelfError(path, f"{what} is not an integer: {bad!r}", line_of_token(path, bad))
    return f.astype(np.int64)


def _is_number(v: object) -> bool:
    try:
        float(v)  # type: ignore[arg-type]
        return True
    except (ValueError, TypeError):
        return False


def scatter_placement(p: Placement, n: int, idx: np.ndarray, values: tuple[np.ndarray, ...]) -> Placement:
    """The n nodes' placement `p` (zeros where it has not n entries) with nodes `idx` set to
    `values` (x, y, orient, fixed)."""
    px = p.x.copy() if len(p.x) == n else np.zeros(n)
    py = p.y.copy() if len(p.y) == n else np.zeros(n)
    po = p.orient.copy() if len(p.orient) == n else np.zeros(n, np.int8)
    pf = p.fixed_flag.copy() if len(p.fixed_flag) == n else np.zeros(n, bool)
    x, y, orient, fixed = values
    px[idx], py[idx], po[idx], pf[idx] = x, y, orient, fixed
    return Placement(px, py, po, pf)


def fmt_numbers(values: np.ndarray) -> np.ndarray:
    """Plain decimals (never exponents) that parse back to the same float64, as a str array."""
    v = np.asarray(values, dtype=np.float64)
    integral = (v == np.round(v)) & (np.abs(v) < 2**53)
    out = np.where(integral, np.where(integral, v, 0).astype(np.int64).astype(str), v.astype(str))
    if not integral.all():
        exp = np.char.find(out, "e") >= 0
        for i in np.flatnonzero(exp):  # rare: only values numpy would print with an exponent
            out[i] = np.format_float_positional(v[i], unique=True, trim="-")
    return out.astype(object)


def join_columns(*cols, sep: str = "\t") -> np.ndarray:
    """Element-wise concatenation of str columns (scalars broadcast), vectorised by numpy.strings."""
    sdt = np.dtypes.StringDType()
    acc = None
    for c in cols:
        arr = np.asarray(c, dtype=sdt)
        acc = arr if acc is None else np.strings.add(np.strings.add(acc, sep), arr)
    return acc


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write, then rename: an interrupted write never leaves a file that looks finished."""
    atomic_write_bytes(path, text.encode())


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write, then rename: an interrupted write never leaves a file that looks finished."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
