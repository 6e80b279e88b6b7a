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
from flow.placer.global_place import GlobalPlacer
from flow.placer.params import PlacerParams


def macro_overlap_share(gp: GlobalPlacer, mac: np.ndarray) -> float:
    """Sum of the movable macros' pairwise overlap areas over the movable area."""
    c = gp.v.detach().cpu().numpy()
    cx, cy, w, h = c[0, : gp.n_mov][mac], c[1, : gp.n_mov][mac], gp.w_np[mac], gp.h_np[mac]
    ox = np.minimum(cx[:, None] + w[:, None] / 2, cx + w / 2) - np.maximum(cx[:, None] - w[:, None] / 2, cx - w / 2)
    oy = np.minimum(cy[:, None] + h[:, None] / 2, cy + h / 2) - np.maximum(cy[:, None] - h[:, None] / 2, cy - h / 2)
    o = np.clip(ox, 0, None) * np.clip(oy, 0, None)
    np.fill_diagonal(o, 0)
    return float(o.sum() / 2 / gp.mov_area)


def main() -> None:
    name, iterations = sys.argv[1], int(sys.argv[2])
    base = PlacerParams()
    extra = {k: type(getattr(base, k))(v) for k, v in (kv.split("=", 1) for kv in sys.argv[3:])}
    design = load_design(name, None)
    placement = design.placement.copy()
    movable = (design.cell_mask | design.macro_mask) & design.movable
    placement.orient[movable] = 0
    gp = GlobalPlacer(design, placement, movable, PlacerParams.from_dict(extra), seed=0, device=torch.device("cpu"))
    mac = design.macro_mask[gp.netlist.mov_idx]
    print(f"{int(mac.sum())} movable macros, {(gp.w_np * gp.h_np)[mac].sum() / gp.mov_area:.3f} of the movable area")
    for done in range(100, iterations + 1, 100):
        gp.run(100)
        s = gp.state
        print(f"{done} hpwl {s['hpwl']:.4g} overflow {s['overflow']:.3f} lambda {s['lam']:.3g} "
              f"macro overlap / movable area {macro_overlap_share(gp, mac):.3f}", flush=True)


if __name__ == "__main__":
    main()
