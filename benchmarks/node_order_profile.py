"""Global placement's gradient with the design's numbering against the netlist's, at 1 and N threads.

    python benchmarks/node_order_profile.py DESIGN [--threads 2] [--rounds 5] [--json OUT.json]

Builds the built-in placer's global placement of DESIGN (fixed macros, the default parameters) once with
`node_order=design` and once with `node_order=netlist` (flow.placer.netlist.locality_order), steps each 60
iterations so the cells are spread as in a real run, then times the WA wirelength kernel, the density
(scatter, solve, gather) and the whole preconditioned gradient. Orders and thread counts alternate round by
round and each keeps its least time, so a machine whose speed drifts moves every column alike; `build_s`
is the netlist's construction (the ordering included), `ceiling` thread_ceiling.py's trivially parallel
loop in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from gp_thread_profile import alternate, emit  # noqa: E402 - the sibling script's timing loop and output


def _placer(design, order: str, threads: int, warm: int):
    import torch

    from flow.placer.global_place import GlobalPlacer
    from flow.placer.params import PlacerParams
    from flow.placer.threads import placer_threads

    movable = design.cell_mask & design.movable
    t = time.perf_counter()
    gp = GlobalPlacer(design, design.placement, movable, PlacerParams(node_order=order), seed=0,
                      device=torch.device("cpu"))
    build = time.perf_counter() - t
    with placer_threads(threads):
        gp.run(warm)
    return gp, build


def profile(design_ref: str, threads: int, rounds: int, warm: int = 60) -> dict:
    from thread_ceiling import _exp_sum

    from flow.bookshelf.locate import load_design
    from flow.placer.ops.wirelength import wirelength_grad

    d = load_design(design_ref)
    a, out = np.random.default_rng(0).random(4_000_000), np.zeros(64)
    _exp_sum(a, out)
    parts, builds, hpwl = {"ceiling": lambda: _exp_sum(a, out)}, {}, {}
    for order in ("design", "netlist"):
        gp, builds[order] = _placer(d, order, threads, warm)
        v = gp.v.clone()
        hpwl[order] = gp.hpwl
        parts[f"wirelength_{order}"] = lambda gp=gp, v=v: wirelength_grad(gp.fnets, v[0], v[1], gp.state["gamma"])
        parts[f"density_{order}"] = lambda gp=gp, v=v: gp.dens.energy_grad_v(v)
        parts[f"gradient_{order}"] = lambda gp=gp, v=v: gp._grad_fn(v)
    times, rows = alternate(parts, threads, rounds)
    for kind in ("wirelength", "density", "gradient"):
        for t in (1, threads):
            rows[f"{kind}_netlist_over_design_{t}"] = round(times[f"{kind}_netlist"][t] / times[f"{kind}_design"][t], 3)
    return {"design": d.name, "movable": int(gp.n_mov), "pins": int(d.num_pins), "threads": threads,
            "rounds": rounds, "warm_iterations": warm, "build_s": {k: round(v, 2) for k, v in builds.items()},
            "hpwl_after_warm": hpwl, "parts": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("design")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--warm", type=int, default=60)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    emit(profile(a.design, a.threads, a.rounds, a.warm), a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
