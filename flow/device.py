"""The one device rule of the project: ``None`` / ``"auto"`` is CUDA when torch sees a GPU, else the CPU;
a CUDA device asked for where there is none is a clear error."""

from __future__ import annotations

import torch

from flow.errors import FlowError


def resolve_device(device: str | torch.device | None = None) -> torch.device:
    """The torch device for ``device`` (None or "auto": CUDA when available, else CPU)."""
    if device is None or str(device) in ("", "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise FlowError(f"device {device!r} is not a torch device (cpu, cuda, cuda:N)") from exc
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise FlowError(f"device {device!r} requested but CUDA is not available")
    return dev
