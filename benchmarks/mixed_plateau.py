"""The mixed-size first leg's plateau (issue 25): run the cells-and-macros global placement of a design in
chunks of 100 iterations (each chunk a new Nesterov run, so its momentum restarts) and print, per chunk, the
HPWL, the overflow, the density weight and the movable macros' pairwise overlap as a share of the movable area.

    python benchmarks/mixed_plateau.py ibm06 1000 [KEY=VALUE placer parameters ...]
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from flow.bookshelf.locate import load_design
from flow.commands.place import _parse_params
from flow.macrolegal.geometry import overlap_pairs
from flow.placer.global_place import GlobalPlacer
from flow.placer.params import PlacerParams


def macro_overlap_share(gp: GlobalPlacer, mac: np.ndarray) -> float:
    """Sum of the movable macros' pairwise overlap areas over the movable area."""
    c = gp.v.detach().cpu().numpy()
    w, h = gp.w_np[mac], gp.h_np[mac]
    x, y = c[0, : gp.n_mov][mac] - 0.5 * w, c[1, : gp.n_mov][mac] - 0.5 * h
    i, j = overlap_pairs(x, y, w, h)
    ox = np.minimum(x[i] + w[i], x[j] + w[j]) - np.maximum(x[i], x[j])
    oy = np.minimum(y[i] + h[i], y[j] + h[j]) - np.maximum(y[i], y[j])
    return float((ox * oy).sum() / gp.mov_area)


def main() -> None:
    name, iterations = sys.argv[1], int(sys.argv[2])
    params = PlacerParams.from_dict(_parse_params(tuple(sys.argv[3:])))  # the KEY=VALUE of `flow place --param`
    design = load_design(name, None)
    placement = design.placement.copy()
    movable = (design.cell_mask | design.macro_mask) & design.movable
    placement.orient[movable] = 0
    gp = GlobalPlacer(design, placement, movable, params, seed=0, device=torch.device("cpu"))
    mac = design.macro_mask[gp.netlist.mov_idx]
    print(f"{int(mac.sum())} movable macros, {(gp.w_np * gp.h_np)[mac].sum() / gp.mov_area:.3f} of the movable area")
    for done in range(100, iterations + 1, 100):
        gp.run(100)
        s = gp.state
        print(f"{done} hpwl {s['hpwl']:.4g} overflow {s['overflow']:.3f} lambda {s['lam']:.3g} "
              f"macro overlap / movable area {macro_overlap_share(gp, mac):.3f}", flush=True)


if __name__ == "__main__":
    from flow.errors import FlowError

    try:
        main()
    except FlowError as exc:
        sys.exit(f"mixed_plateau: {exc}")
