"""Where one global-placement gradient evaluation spends its time, at 1 and N threads side by side.

    python benchmarks/gp_thread_profile.py DESIGN [--threads 2] [--rounds 7] [--json OUT.json]

Builds the built-in placer's global placement of DESIGN (fixed macros, the default parameters), steps it 60
iterations so the cells are spread as in a real run, then times each part of one evaluation: the WA
wirelength kernel, the density scatter + solve + gather, the whole preconditioned gradient, and one
Nesterov step (its vector arithmetic included), the last two again with torch's vector arithmetic
(`*_torch_vector`: the preconditioned gradient and Nesterov's points as before flow.placer.ops.vector; the
density's field buffers stay on the kernels), those two operations alone on either backend (`points_*`,
`precondition_*`, the second with its copy of the density gradient), and `ceiling`, thread_ceiling.py's
trivially parallel loop. The thread counts alternate round by round and each part keeps its least time,
so a machine whose speed drifts moves both columns alike. `wall_ratio` per part is N threads over 1; read
it against the ceiling's of the same run (what a second core gives at all on this machine).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def alternate(parts: dict, threads: int, rounds: int, before=None) -> tuple[dict, dict]:
    """Each part's least time at 1 and `threads` threads over `rounds` rounds that alternate the counts
    (``before(name)`` runs ahead of each part's call, untimed); returns (seconds by part and count, rows of
    ms_1 / ms_n / wall_ratio)."""
    from flow.placer.threads import placer_threads

    times = {n: {1: float("inf"), threads: float("inf")} for n in parts}
    for _ in range(rounds):
        for t in (1, threads):
            with placer_threads(t):
                for name, fn in parts.items():
                    if before is not None:
                        before(name)
                    s = time.perf_counter()
                    fn()
                    times[name][t] = min(times[name][t], time.perf_counter() - s)
    rows = {n: {"ms_1": round(1e3 * t[1], 2), "ms_n": round(1e3 * t[threads], 2),
                "wall_ratio": round(t[threads] / t[1], 3)} for n, t in times.items()}
    return times, rows


def emit(out: dict, path: Path | None) -> None:
    """Print the result as JSON, and write it to `path` when given."""
    text = json.dumps(out, indent=2)
    print(text)
    if path:
        path.write_text(text + "\n")


def profile(design_ref: str, threads: int, rounds: int, warm_iterations: int = 60) -> dict:
    import torch

    from flow.bookshelf.locate import load_design
    from flow.placer.global_place import GlobalPlacer
    from flow.placer.nesterov import Nesterov
    from flow.placer.ops.vector import nesterov_points, precondition
    from flow.placer.ops.wirelength import wirelength_grad
    from flow.placer.params import PlacerParams
    from flow.placer.threads import placer_threads

    sys.path.insert(0, str(Path(__file__).parent))
    from thread_ceiling import _exp_sum

    d = load_design(design_ref)
    movable = d.cell_mask & d.movable
    gp = GlobalPlacer(d, d.placement, movable, PlacerParams(), seed=0, device=torch.device("cpu"))
    with placer_threads(threads):
        gp.run(warm_iterations)
    v, backend = gp.v.clone(), gp.backend
    opt = Nesterov(v, gp._grad_fn, gp.project, init_step=0.1 * gp.bin_size, max_backtracks=1, points=gp._points)
    a, out = np.random.default_rng(0).random(4_000_000), np.zeros(64)
    _exp_sum(a, out)
    parts = {
        "ceiling": lambda: _exp_sum(a, out),
        "wirelength": lambda: wirelength_grad(gp.fnets, v[0], v[1], gp.state["gamma"]),
        "density": lambda: gp.dens.energy_grad_v(v),
        "gradient": lambda: gp._grad_fn(v),
        "nesterov_step": opt.step,
    }
    gwx, gwy, gd, _, _ = gp._grads(v)
    u = gp.project(v + 0.5 * gd)
    for be in ("numba", "torch"):  # the vector kernels alone, on the real arrays
        parts[f"points_{be}"] = lambda be=be: nesterov_points(v, gd, u, 0.7, 0.3, gp.lo, gp.hi, be)
        parts[f"precondition_{be}"] = lambda be=be: precondition(gd.clone(), gwx, gwy, gp.pins_all, gp.pre_area,
                                                                 1e-3, be)
    opt_ref = Nesterov(v, gp._grad_fn, gp.project, init_step=0.1 * gp.bin_size, max_backtracks=1)
    parts["gradient_torch_vector"] = lambda: gp._grad_fn(v)
    parts["nesterov_step_torch_vector"] = opt_ref.step  # the same step with torch's vector arithmetic

    def pick_backend(name: str) -> None:
        gp.backend = "torch" if name.endswith("_torch_vector") else backend

    _, rows = alternate(parts, threads, rounds, before=pick_backend)
    gp.backend = backend
    return {"design": d.name, "movable": int(gp.n_mov), "fillers": int(gp.n_all - gp.n_mov),
            "bins": [gp.dens.nbx, gp.dens.nby], "threads": threads, "rounds": rounds, "parts": rows,
            "numpy": np.__version__}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("design")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    emit(profile(a.design, a.threads, a.rounds), a.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
