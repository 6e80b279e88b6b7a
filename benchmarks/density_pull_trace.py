"""The density's pull on the wirelength's along a global-placement leg (the trace behind
`PlacerParams.density_ramp_ratio`): lambda |grad D|_1 / |grad WL|_1, the overflow and the HPWL every
``--every`` iterations of one leg of the cells and movable macros (the mixed-size first leg) from the
centre, on one thread. Prints one JSON line per row.

    python benchmarks/density_pull_trace.py ibm06 --iterations 450 [--param density_ramp_ratio=0]
"""

from __future__ import annotations

import argparse
import json

import torch

from flow.bookshelf.locate import load_design
from flow.commands.place import _parse_params
from flow.placer.global_place import GlobalPlacer
from flow.placer.params import PlacerParams
from flow.placer.threads import placer_threads


def trace(design: str, iterations: int, every: int, params: PlacerParams, seed: int) -> list[dict]:
    """The rows of one first leg's trace."""
    d = load_design(design)
    movable = (d.cell_mask | d.macro_mask) & d.movable
    start = d.placement.copy()
    start.orient[movable] = 0
    norms: list[tuple[float, float]] = []
    rows: list[dict] = []
    with placer_threads(1):
        gp = GlobalPlacer(d, start, movable, params, seed=seed, device=torch.device("cpu"))
        grads = gp._grads

        def measured(v):  # the same gradients, their L1 norms kept
            gwx, gwy, gd, hp, mreal = grads(v)
            norms.append((float(gwx.abs().sum() + gwy.abs().sum()), float(gd.abs().sum())))
            return gwx, gwy, gd, hp, mreal

        gp._grads = measured

        def row(ctrl) -> None:
            if ctrl.iteration % every == 0:
                gw, gdn = norms[-1]
                rows.append({"iteration": ctrl.iteration, "pull": ctrl.density_weight * gdn / max(gw, 1e-30),
                             "overflow": ctrl.overflow, "hpwl": gp.state["hpwl"], "weight": ctrl.density_weight})

        gp.run(iterations, on_step=row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("design")
    ap.add_argument("--iterations", type=int, default=450)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--param", action="append", default=[], help="placer KEY=VALUE")
    args = ap.parse_args()
    params = PlacerParams.from_dict(_parse_params(tuple(args.param)))
    for r in trace(args.design, args.iterations, args.every, params, args.seed):
        print(json.dumps({k: (float(f"{v:.6g}") if isinstance(v, float) else v) for k, v in r.items()}))


if __name__ == "__main__":
    main()
