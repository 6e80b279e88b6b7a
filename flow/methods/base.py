"""The method protocol: a method turns a design into a macro placement (pads and cells untouched)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from flow.design import Design, Placement


@dataclass
class MethodResult:
    """A sampled placement (only macros moved), the effective parameters and a report."""

    placement: Placement
    params: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


@runtime_checkable
class MacroMethod(Protocol):
    name: str

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult: ...


def macros_only(design: Design, placement: Placement, movable: np.ndarray | None = None) -> Placement:
    """`placement`'s positions for the movable macros, the design's own for every other node."""
    mask = (design.macro_mask & design.movable) if movable is None else movable
    out = design.placement.copy()
    out.x[mask] = placement.x[mask]
    out.y[mask] = placement.y[mask]
    out.orient[mask] = placement.orient[mask]
    return out
