"""Safe unpacking of a `.tar.gz`, inflated once: only regular files and folders whose paths stay inside the target.

A member with an absolute path, a `..` component, a symlink or hardlink, a device or a FIFO is refused
(the whole archive is); a corrupt or truncated archive is a FlowError. Files are written by us, not by
`tarfile.extract`, so no member chooses its own mode, owner or time.
"""

from __future__ import annotations

import gzip
import shutil
import tarfile
import zlib
from pathlib import Path, PurePosixPath

from flow.errors import FlowError

BROKEN = (tarfile.TarError, EOFError, zlib.error, gzip.BadGzipFile, OSError)


def _check_member(archive: str, m: tarfile.TarInfo) -> PurePosixPath:
    """The member's relative path, or a FlowError saying why it is refused."""
    name = m.name
    path = PurePosixPath(name)
    if name.startswith(("/", "\\")) or path.is_absolute() or (len(name) > 1 and name[1] == ":"):
        raise FlowError(f"{archive}: refused member {name!r}: absolute path")
    if ".." in path.parts or "\\" in name:
        raise FlowError(f"{archive}: refused member {name!r}: it would land outside the destination")
    if m.issym() or m.islnk():
        raise FlowError(f"{archive}: refused member {name!r}: a link (to {m.linkname!r})")
    if m.isdev() or m.isfifo():
        raise FlowError(f"{archive}: refused member {name!r}: a device or FIFO")
    if not (m.isfile() or m.isdir()):
        raise FlowError(f"{archive}: refused member {name!r}: not a regular file or folder (type {m.type!r})")
    return path


def _drain(fh: gzip.GzipFile) -> None:
    """Read a gzip stream to its end (its CRC and length are checked there)."""
    while fh.read(1 << 22):
        pass


def safe_unpack(archive: Path, dest: Path, label: str | None = None) -> list[Path]:
    """Unpack `archive` into the existing folder `dest`, inflating it once: each member is checked as
    the stream reaches it, then the rest of the gzip stream is read to its CRC. Returns the files
    written; on a refused member or a corrupt archive, a FlowError and nothing written is left.
    Errors name the archive as `label` (e.g. its URL) when given."""
    archive, dest = Path(archive), Path(dest)
    name = label or str(archive)
    written: list[Path] = []
    made: list[Path] = []
    try:
        with gzip.open(archive, "rb") as gz:
            with tarfile.open(fileobj=gz, mode="r|") as tf:
                for m in tf:
                    _unpack_member(name, tf, m, dest, written, made)
            _drain(gz)
    except BaseException as exc:
        _remove(written, made)
        if isinstance(exc, BROKEN) and not isinstance(exc, FlowError):
            raise FlowError(f"{name}: corrupt or truncated archive ({type(exc).__name__}: {exc})") from None
        raise
    return written


def _unpack_member(name: str, tf: tarfile.TarFile, m: tarfile.TarInfo, dest: Path, written: list[Path],
                   made: list[Path]) -> None:
    """Write the member `m` (the stream's current one) under `dest`, or refuse it (FlowError); the files
    and folders made go into `written` and `made`."""
    rel = _check_member(name, m)
    target = dest.joinpath(*rel.parts) if rel.parts else dest
    if not target.resolve().is_relative_to(dest.resolve()):
        raise FlowError(f"{name}: refused member {m.name!r}: it would land outside the destination")
    folder = target if m.isdir() else target.parent
    for p in reversed([folder, *folder.parents]):
        if not p.exists() and p.is_relative_to(dest):
            p.mkdir()
            made.append(p)
    if m.isdir():
        return
    src = tf.extractfile(m)
    written.append(target)
    with target.open("wb") as out:
        shutil.copyfileobj(src, out, 1 << 20)


def _remove(written: list[Path], made: list[Path]) -> None:
    """Remove the files and then the folders an unpacking made (best effort)."""
    for f in written:
        f.unlink(missing_ok=True)
    for d in reversed(made):
        try:
            d.rmdir()
        except OSError:
            pass


def gunzip_members(files: list[Path], archive: str) -> list[Path]:
    """Decompress the `.gz` files among `files` beside themselves (some archives gzip each file)."""
    out = []
    for f in files:
        if f.suffix != ".gz":
            out.append(f)
            continue
        plain = f.with_suffix("")
        try:
            with gzip.open(f, "rb") as src, plain.open("wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
        except BROKEN as exc:
            raise FlowError(f"{archive}: corrupt member {f.name} ({exc})") from None
        f.unlink()
        out.append(plain)
    return out
