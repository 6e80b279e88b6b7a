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
    macros legal (cells at their GP positions), the GP iteration count and the density weight the cells'
    leg starts from (before `mixed_density_weight_factor`): the first leg's at its plateau's start
    (:class:`PlateauStop`), else its final one."""
    from flow.macrolegal import legalize_macros

    d = design
    macros = d.macro_mask & d.movable
    movable = (d.cell_mask | d.macro_mask) & d.movable
    out = placement.copy()
    out.orient[movable] = 0
    t = time.perf_counter()
    leg = dataclasses.replace(params, max_iterations=min(params.max_iterations, params.mixed_max_iterations))
    plateau = PlateauStop(params.mixed_plateau_overflow, params.mixed_plateau_iterations)
    gp = global_place(d, out, movable, leg, seed=seed, device=device, logf=logf, progress=progress,
                      on_step=plateau)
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
    weight = plateau.weight_or(gp.density_weight)
    if logf:
        logf.write(f"# mixed first leg: plateau from iteration {plateau.start}, stopped at {gp.iterations}; "
                   f"the cells' leg from the weight {weight:.4g}\n")
    return out, gp.iterations, weight


class PlateauStop:
    """The mixed-size first leg's ``on_step`` hook: the plateau starts at the first iteration whose
    overflow is under ``overflow`` (``mixed_plateau_overflow``; its density weight is kept: the cells' leg
    starts from it), and the leg stops ``length`` (``mixed_plateau_iterations``) later (0: never)."""

    def __init__(self, overflow: float, length: int):
        self.overflow, self.length = overflow, length
        self.start: int | None = None
        self.weight: float | None = None

    def weight_or(self, last: float) -> float:
        """The density weight the cells' leg starts from: the one at the plateau's start, else ``last``
        (the leg's final weight, when it never reached the plateau)."""
        return last if self.weight is None else self.weight

    def __call__(self, ctrl) -> None:
        if self.start is None and ctrl.overflow < self.overflow:
            self.start, self.weight = ctrl.iteration, ctrl.density_weight
        if self.start is not None and self.length and ctrl.iteration - self.start >= self.length:
            ctrl.stop()
