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
    """A method's capabilities are optional class attributes, read only through :func:`capabilities`:
    ``places_cells`` (returns a full placement, see the module docstring), ``uses_placer`` (its sample
    runs the seed's cell placer, DREAMPlace or built-in: it gets ``placer``, ``placer_params`` and
    ``timeout`` in its options), ``uses_builtin_placer`` (its sample runs the built-in placer's
    operators whatever the seed's placer: it gets ``placer_params``), ``needs_model`` (it reads a
    checkpoint), ``warm_cells`` (it may hand the seed's cell placer the std cells it spread around its
    macros: it gets ``cell_placer_warm``, whether that placer goes on from them; a result that does returns
    the cells in its placement and ``info["warm_cells"] = {"density_weight": w}``, the weight the cells'
    global placement goes on from). The sample stage's code identity follows from them."""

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


@dataclass(frozen=True)
class Capabilities:
    places_cells: bool = False
    uses_placer: bool = False
    uses_builtin_placer: bool = False
    needs_model: bool = False
    warm_cells: bool = False


def capabilities(method: object) -> Capabilities:
    """What `method` declares (see :class:`MacroMethod`); False for what it does not."""
    return Capabilities(**{k: bool(getattr(method, k, False)) for k in Capabilities.__dataclass_fields__})


def places_cells(method: object) -> bool:
    """Whether `method` returns a full placement (macros and cells) that the flow must not re-place."""
    return capabilities(method).places_cells
