"""Files MacroDiff+ writes and reads back (checkpoints, dataset variants): written atomically (a temporary
file, then rename), read with ``torch.load(weights_only=True)`` after the zip archive's CRC check."""

from __future__ import annotations

import os
import tempfile
import zlib
from pathlib import Path

import torch

from macrodiff.errors import MacroDiffError


def atomic_save(obj, path: Path) -> None:
    """torch.save to a temporary file in the same folder, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def safe_load(path: Path, what: str):
    """``torch.load(..., weights_only=True)``: tensors and plain containers only, never code.

    The zip archive's CRCs are checked first (torch itself does not): a corrupt file is a clear error,
    not a model with garbage weights. A file that needs more than tensors (a pickled object, a file that
    would run code) is refused with an error naming the file and what it is."""
    check_archive(Path(path), what)
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a truncated file, or one that is not plain tensors and containers
        raise MacroDiffError(f"{path}: refused: not a {what} of plain tensors and values "
                             f"({_first_reason(exc)}); it was not loaded, nothing in it ran") from None


def check_archive(path: Path, what: str) -> None:
    """A MacroDiffError naming ``path`` when it is not a zip archive whose members all match their CRC."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, NotImplementedError) as exc:
        raise MacroDiffError(f"{path}: corrupt {what}: not a readable torch zip archive ({exc})") from None
    except zlib.error as exc:
        raise MacroDiffError(f"{path}: corrupt {what}: a member does not inflate ({exc})") from None
    if bad is not None:
        raise MacroDiffError(f"{path}: corrupt {what}: member {bad!r} fails its CRC check") from None


def _first_reason(exc: Exception) -> str:
    """The first line of ``exc``'s message, without torch's advice to load with weights_only=False
    (which would defeat the very check that refused the file)."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    keep = [ln for ln in lines if "weights_only" not in ln and "WeightsUnpickler" not in ln]
    return (keep or lines or [type(exc).__name__])[0][:300]
