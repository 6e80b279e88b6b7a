"""Where may the mixed-size first leg stop (issue 25)? Run the cells-and-macros global placement of a design
once, snapshot it at the given iterations (one Nesterov run, so the snapshots are the trajectory the placer
itself takes), and finish every snapshot the way `flow.placer.api.place` does (macro legalization, the cells'
leg from half the first leg's density weight where its plateau began, legalization, detailed placement).
Prints one JSON line per snapshot: its iteration, the placer's HPWL and overflow there, and the final exact
HPWL.

    python benchmarks/mixed_stop_screen.py ibm06 --seed 0 --at 400,500,600,800,1000 [--param KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import time

import torch

from flow.bookshelf.locate import load_design
from flow.commands.place import _parse_params
from flow.macrolegal import legalize_macros
from flow.metrics import hpwl
from flow.metrics.legality import check_legality
from flow.placer.api import mixed_cells_leg
from flow.placer.global_place import GlobalPlacer
from flow.placer.mixed import PlateauStop
from flow.placer.params import PlacerParams


def snapshots(design, params: PlacerParams, seed: int, at: list[int]) -> tuple[list[dict], float]:
    """The first leg's state at each iteration of `at` (or where the leg stopped before): positions,
    HPWL, overflow and the density weight the flow's cells' leg would start from there (the plateau's,
    :class:`flow.placer.mixed.PlateauStop`, else the iteration's own). Returns them and the leg's CPU seconds."""
    placement = design.placement.copy()
    movable = (design.cell_mask | design.macro_mask) & design.movable
    placement.orient[movable] = 0
    t = time.process_time()
    gp = GlobalPlacer(design, placement, movable, params, seed=seed, device=torch.device("cpu"))
    sel = gp.select(gp.movable_nodes)
    plateau = PlateauStop(params.mixed_plateau_overflow, 0)  # where the plateau begins; no stop
    taken: list[dict] = []

    def take(iteration: int, centres: torch.Tensor, weight: float) -> None:
        c = centres.detach().cpu().double().numpy()
        taken.append({"iteration": iteration, "cx": c[0], "cy": c[1], "gp_hpwl": gp.state["hpwl"],
                      "overflow": gp.state["overflow"],
                      "lam": weight if plateau.weight is None else plateau.weight,
                      "cpu_s": time.process_time() - t})

    def hook(ctrl) -> None:
        plateau(ctrl)
        if ctrl.iteration in at:
            take(ctrl.iteration, ctrl.centres(sel), ctrl.density_weight)

    gp.run(max(at), on_step=hook)
    if not taken or taken[-1]["iteration"] != gp.iterations:  # stopped early: its last iterate too
        take(gp.iterations, gp.v[:, : gp.n_mov], gp.density_weight)
    for s in taken:
        s["nodes"], s["w"], s["h"] = gp.movable_nodes, gp.w_np, gp.h_np
    return taken, time.process_time() - t


def finish(design, params: PlacerParams, seed: int, snap: dict, cells_lam: float | None = None) -> dict:
    """The rest of `place(mixed=True)` from one snapshot; `cells_lam` the cells' leg's starting density
    weight instead of the flow's (0: the placer's own initial rule; negative: the flow's)."""
    out = design.placement.copy()
    movable = (design.cell_mask | design.macro_mask) & design.movable
    out.orient[movable] = 0
    nodes = snap["nodes"]
    out.x[nodes], out.y[nodes] = snap["cx"] - 0.5 * snap["w"], snap["cy"] - 0.5 * snap["h"]
    t = time.process_time()
    ml = legalize_macros(design, out, movable=design.macro_mask & design.movable)
    weight, leg_params = snap["lam"], params
    if cells_lam == 0:
        leg_params = dataclasses.replace(params, mixed_cells_restart=True)
    elif cells_lam is not None and cells_lam > 0:
        weight = cells_lam / params.mixed_density_weight_factor
    lam2 = None if leg_params.mixed_cells_restart else weight * params.mixed_density_weight_factor
    final, it2, _ = mixed_cells_leg(design, ml.placement, leg_params, weight, seed=seed, device=torch.device("cpu"),
                                    logf=io.StringIO(), progress=False, times={})
    return {"iteration": snap["iteration"], "gp_hpwl": round(snap["gp_hpwl"], 1),
            "overflow": round(snap["overflow"], 4), "lam": snap["lam"], "cells_lam": lam2,
            "macro_disp": round(ml.displacement_total, 1),
            "cells_iterations": it2, "hpwl": round(hpwl(design, final), 1),
            "legal": bool(check_legality(design, final).legal),
            "cpu_first_leg_s": round(snap["cpu_s"], 2), "cpu_rest_s": round(time.process_time() - t, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("design")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--at", default="400,500,600,700,800,1000")
    ap.add_argument("--param", action="append", default=[])
    ap.add_argument("--tag", default="")
    ap.add_argument("--cells-lam", type=float, action="append", default=None,
                    help="the cells' leg's starting density weight (repeatable; 0: the placer's own rule; "
                    "-1: the flow's)")
    args = ap.parse_args()
    params = PlacerParams.from_dict(_parse_params(tuple(args.param)))
    design = load_design(args.design, None)
    at = sorted(int(a) for a in args.at.split(","))
    snaps, _ = snapshots(design, params, args.seed, at)
    for snap in snaps:
        for lam in args.cells_lam or [None]:
            row = {"design": args.design, "seed": args.seed, "tag": args.tag,
                   **finish(design, params, args.seed, snap, lam)}
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
