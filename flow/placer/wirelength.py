"""A compatibility name: `benchmarks/bench_placer_curve.py` (kept by the benchmark owners) asks this module
which kernels a size gets. The wirelength operator is `flow.placer.ops.wirelength`; the choice is
`flow.placer.ops.backend.pick_backend`."""

from __future__ import annotations

import torch

from flow.placer.ops.backend import AUTO_NUMBA_DP_CELLS, AUTO_NUMBA_NODES, pick_backend

__all__ = ["AUTO_NUMBA_DP_CELLS", "AUTO_NUMBA_NODES", "check_kernel"]


def check_kernel(kernel: str, device: torch.device | str, n_mov: int = 0, auto_from: int = AUTO_NUMBA_NODES) -> str:
    """"numba" or "torch" (any stage's other backend) as `pick_backend` decides for `n_mov` movable nodes,
    with the detailed-placement size rule when `auto_from` is AUTO_NUMBA_DP_CELLS."""
    stage = "cells" if auto_from == AUTO_NUMBA_DP_CELLS else "global"
    return "numba" if pick_backend(kernel, n_mov, stage=stage, device=device) == "numba" else "torch"
