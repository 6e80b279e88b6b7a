"""Typed errors with context; the CLI turns them into a message and a non-zero exit."""

from __future__ import annotations

from pathlib import Path


class FlowError(Exception):
    """Base class of every error the flow reports to the user."""


class BookshelfError(FlowError):
    """Bad Bookshelf input: names the file and, where known, the line."""

    def __init__(self, path: str | Path, message: str, line: int | None = None):
        self.path = Path(path)
        self.line = line
        where = f"{self.path}:{line}" if line is not None else str(self.path)
        super().__init__(f"{where}: {message}")


class PlacementError(FlowError):
    """A placement that is bad input (NaN, outside the die) or that a stage could not make legal."""


class ExternalToolError(FlowError):
    """An external program (DREAMPlace) failed: names the log and says why."""

    def __init__(self, message: str, log: str | Path | None = None, tail: str = ""):
        self.log = log
        self.tail = tail
        text = message + (f" (log: {log})" if log else "")
        if tail:
            text += "\n--- log tail ---\n" + tail
        super().__init__(text)
