"""The one place the placer's operators get their backend: `pick_backend`, from `PlacerParams.kernels` and the
problem's size, once per stage; the stage hands the name down (global placement to `FlatNets` and
`ElectroDensity`, legalization and detailed placement through `cell_ops`'s table).

`PlacerParams.kernels`: "numba" everywhere; "torch" the other backend of each stage (named for global
placement, whose other backend is torch, the only GPU path; legalization and detailed placement run numpy
and plain Python there); "auto" (the default) numba on the CPU from `AUTO_FROM[stage]` movable nodes or
cells, the other backend below (numba's load then costs more than it saves). Global placement's two
backends agree to float32 rounding; the cell stages' make the same moves, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from flow.errors import FlowError
from flow.placer.ops import abacus, independent, ism, net_bbox, pair_cost, rows, shift

KERNELS = ("auto", "numba", "torch")
# global placement: from ICCAD04 size on (ibm04, 27k cells: 20 % less per gradient evaluation)
AUTO_NUMBA_NODES = 10_000
# legalization and detailed placement make the same moves on both backends, so from where numba is faster
AUTO_NUMBA_DP_CELLS = 5_000
AUTO_FROM = {"global": AUTO_NUMBA_NODES, "cells": AUTO_NUMBA_DP_CELLS}
# each stage's backend besides numba
OTHER = {"global": "torch", "cells": "numpy"}


def pick_backend(kernels: str, n: int, *, stage: str, device: torch.device | str = "cpu") -> str:
    """The backend of `stage` ("global": global placement; "cells": legalization and detailed placement) for
    PlacerParams.kernels = `kernels` on `n` movable nodes or cells: "numba", or OTHER[stage]; a FlowError says
    why a choice cannot run here."""
    if kernels not in KERNELS:
        raise FlowError(f"placer kernels {kernels!r}: expected 'auto', 'torch' or 'numba'")
    cpu = getattr(device, "type", str(device)) == "cpu"
    if kernels == "numba" and not cpu:
        raise FlowError(f"placer kernels 'numba' run on the CPU only (device {device})")
    numba = kernels == "numba" or (kernels == "auto" and cpu and n >= AUTO_FROM[stage])
    return "numba" if numba else OTHER[stage]


@dataclass(frozen=True)
class CellOps:
    """Legalization's and detailed placement's operators on one backend (each from its module in
    flow.placer.ops; the sequential reorder has one backend and is called directly)."""

    backend: str
    abacus: Callable
    others_bbox: Callable
    hpwl: Callable
    independent: Callable
    rows: Callable
    median: Callable
    gain_x: Callable
    pair_cost: Callable
    cost_at: Callable
    ism_cost: Callable


CELL_OPS = {
    "numba": CellOps("numba", abacus.abacus_numba, net_bbox.others_bbox_numba, net_bbox.hpwl_numba,
                     independent.luby_numba, rows.rows_numba, shift.median_numba, shift.gain_x_numba,
                     pair_cost.pair_cost_numba, pair_cost.cost_at_numba, ism.ism_cost_numba),
    "numpy": CellOps("numpy", abacus.abacus_python, net_bbox.others_bbox_numpy, net_bbox.hpwl_numpy,
                     independent.luby_numpy, rows.rows_numpy, shift.median_numpy, shift.gain_x_numpy,
                     pair_cost.pair_cost_numpy, pair_cost.cost_at_numpy, ism.ism_cost_numpy),
}


def cell_ops(backend: str) -> CellOps:
    """The cell stages' operators on `backend` ("numba" or "numpy", as `pick_backend` names it)."""
    if backend not in CELL_OPS:
        raise FlowError(f"cell operators' backend {backend!r}: expected one of {tuple(CELL_OPS)}")
    return CELL_OPS[backend]
