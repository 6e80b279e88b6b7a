"""MacroDiff+ errors: all are FlowError subclasses, so the CLIs print them as one line."""

from __future__ import annotations

from flow.errors import FlowError


class MacroDiffError(FlowError):
    """Bad input to a MacroDiff+ stage (design, graph, checkpoint, dataset)."""


class CheckpointError(MacroDiffError):
    """A checkpoint file that is missing, unreadable or lacks its config."""
