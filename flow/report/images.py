"""Pictures in the report: embedded as base64 data URIs (one self-contained file) or written into a folder
beside it (`--images-beside`), and drawn with flow.plot where a run left no PNG."""

from __future__ import annotations

import base64
import re
import tempfile
from pathlib import Path

from flow.bookshelf.text import atomic_write_bytes
from flow.report.designs import FoundDesign

MIME = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".svg": "image/svg+xml"}


class Images:
    """Turns picture bytes into an `<img src>`: a data URI, or a file in `beside` (relative to the report)."""

    def __init__(self, beside: Path | None = None) -> None:
        self.beside = beside
        self._done: dict[str, str] = {}
        self.count = 0
        self.bytes = 0

    def add(self, data: bytes, suffix: str, name: str) -> str:
        self.count += 1
        self.bytes += len(data)
        if self.beside is None:
            return f"data:{MIME[suffix]};base64,{base64.b64encode(data).decode('ascii')}"
        safe = re.sub(r"[^A-Za-z0-9._-]+", "_", name)
        target = self.beside / f"{self.count:03d}-{safe}{suffix}"
        atomic_write_bytes(target, data)
        return f"{self.beside.name}/{target.name}"

    def file(self, path: Path, name: str) -> str:
        """The src of a picture file (each file is added once)."""
        key = str(Path(path).resolve())
        if key not in self._done:
            self._done[key] = self.add(Path(path).read_bytes(), Path(path).suffix.lower(), name)
        return self._done[key]

    def draw(self, found: FoundDesign, pl: Path | None, title: str, name: str) -> str | None:
        """A placement picture drawn from a stage's `.pl`, once per file (None without the design or the file)."""
        from flow.plot import plot_placement

        return self._drawn("drawn", plot_placement, found, pl, title, name)

    def draw_congestion(self, found: FoundDesign, pl: Path | None, title: str, name: str) -> str | None:
        """The RUDY congestion map of a stage's `.pl`, once per file (None without the design or the file)."""
        from flow.plot import plot_congestion

        return self._drawn("congestion", plot_congestion, found, pl, title, name)

    def _drawn(self, kind: str, plot, found: FoundDesign, pl: Path | None, title: str, name: str) -> str | None:
        """`plot(design, placement, png, title=, dpi=)` of a stage's `.pl`, drawn once per (kind, file)."""
        if found.design is None or pl is None or not pl.is_file():
            return None
        key = f"{kind}:{Path(pl).resolve()}"
        if key not in self._done:
            from flow.bookshelf import read_placement

            with tempfile.TemporaryDirectory(prefix="flow-report-") as tmp:
                png = plot(found.design, read_placement(pl, found.design), Path(tmp) / "p.png", title=title, dpi=100)
                self._done[key] = self.add(png.read_bytes(), ".png", name)
        return self._done[key]
