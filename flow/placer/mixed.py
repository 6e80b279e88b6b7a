"""Mixed-size mode, first half: cells and movable macros in one global placement, then the macros are
legalized by the shared macro legalizer (`flow.placer.api.place` then runs the cells' GP leg from their
spread positions around the legal macros, and their legalization and detailed placement)."""

from __future__ import annotations

import dataclasses
import time

import torch

from flow.design import Design, Placement
from flow.placer.global_place import global_place
from flow.placer.params import PlacerParams


def place_mixed(design: Design, placement: Placement, params: PlacerParams, *, seed: int, device: torch.device,
                logf, progress: bool, times: dict) -> tuple[Placement, int, float]:
    """GP of cells + movable macros, then macro legalization. Returns the placement with the
    macros legal (cells at their GP positions), the GP iteration count and the final density weight."""
    from flow.macrolegal import legalize_macros

    d = design
    macros = d.macro_mask & d.movable
    movable = (d.cell_mask | d.macro_mask) & d.movable
    out = placement.copy()
    out.orient[movable] = 0
    t = time.perf_counter()
    leg = dataclasses.replace(params, max_iterations=min(params.max_iterations, params.mixed_max_iterations))
    gp = global_place(d, out, movable, leg, seed=seed, device=device, logf=logf, progress=progress)
    out.x[gp.mov_idx], out.y[gp.mov_idx] = gp.x, gp.y
    times["global_mixed"] = time.perf_counter() - t
    t = time.perf_counter()
    if macros.any():
        ml = legalize_macros(d, out, movable=macros)
        out = ml.placement.copy()
        if logf:
            logf.write(f"# macro legalization: moved {ml.moved}, displacement total {ml.displacement_total:.6g} "
                       f"max {ml.displacement_max:.6g}\n")
    times["legalize_macros"] = time.perf_counter() - t
    return out, gp.iterations, gp.density_weight
