"""The method protocol: a method turns a design into a macro placement (pads and cells untouched).

A method whose class sets `places_cells = True` returns a FULL placement instead: macros and std cells
placed together by one run (e.g. mixed-size placement), legalized by the placer that made it. The flow
then does not legalize its macros or place its cells again (stages `legalize` and `place` pass the
placement through and say so); the finalize stage checks it, and evaluation scores it as returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from flow.design import Design, Placement


@dataclass
class MethodResult:
    """A sampled placement (only macros moved, or every movable node for a method that `places_cells`),
    the effective parameters and a report (`info["warnings"]` reach the user)."""

    placement: Placement
    params: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


@runtime_checkable
class MacroMethod(Protocol):
    name: str
    # optional class attribute `places_cells: bool` (default False): see the module docstring

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult: ...


def macros_only(design: Design, placement: Placement, movable: np.ndarray | None = None) -> Placement:
    """`placement`'s positions for the movable macros, the design's own for every other node."""
    mask = (design.macro_mask & design.movable) if movable is None else movable
    out = design.placement.copy()
    out.x[mask] = placement.x[mask]
    out.y[mask] = placement.y[mask]
    out.orient[mask] = placement.orient[mask]
    return out


def places_cells(method: object) -> bool:
    """Whether `method` returns a full placement (macros and cells) that the flow must not re-place."""
    return bool(getattr(method, "places_cells", False))
