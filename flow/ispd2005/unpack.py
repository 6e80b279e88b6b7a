"""Safe unpacking of a `.tar.gz`: only regular files and folders whose paths stay inside the target.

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


def check_gzip(archive: Path, label: str | None = None) -> None:
    """Read the whole gzip stream (tar stops at its end marker and may never reach the CRC)."""
    try:
        with gzip.open(archive, "rb") as fh:
            while fh.read(1 << 22):
                pass
    except BROKEN as exc:
        raise FlowError(f"{label or archive}: corrupt or truncated archive ({type(exc).__name__}: {exc})") from None


def safe_unpack(archive: Path, dest: Path, label: str | None = None) -> list[Path]:
    """Check, then unpack `archive` into the existing folder `dest`; returns the files written.
    Errors name the archive as `label` (e.g. its URL) when given."""
    archive, dest = Path(archive), Path(dest)
    check_gzip(archive, label)
    name = label or str(archive)
    root = dest.resolve()
    written = []
    try:
        with tarfile.open(archive, "r:gz") as tf:
            for m in tf:
                rel = _check_member(name, m)
                target = dest.joinpath(*rel.parts) if rel.parts else dest
                if not target.resolve().is_relative_to(root):
                    raise FlowError(f"{name}: refused member {m.name!r}: it would land outside the destination")
                if m.isdir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                src = tf.extractfile(m)
                with target.open("wb") as out:
                    shutil.copyfileobj(src, out, 1 << 20)
                written.append(target)
    except FlowError:
        raise
    except BROKEN as exc:
        raise FlowError(f"{name}: corrupt or truncated archive ({type(exc).__name__}: {exc})") from None
    return written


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
