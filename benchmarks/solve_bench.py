"""The density operator's Poisson solve on the CPU: scipy.fft's passes (`flow.placer.ops.dct.poisson_cpu`,
the CPU's default) against torch's real FFTs (`Spectral1D`, the GPU's), side by side in one process on one
thread, the least of 10 rounds of 20 solves each (float32, the placer's, unless --dtype). Prints one JSON
line per grid size.

    python benchmarks/solve_bench.py --bins 128,256,512
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from flow.placer.ops.density import ElectroDensity
from flow.placer.threads import placer_threads


def solve_ms(dens: ElectroDensity, rho: torch.Tensor, scipy_passes: bool, rounds: int = 10, solves: int = 20) -> float:
    """Least milliseconds per field solve (the placer's: both fields, no potential)."""
    dens.cpu = scipy_passes
    best = float("inf")
    for _ in range(rounds):
        t = time.process_time()
        for _ in range(solves):
            dens._solve(rho, dens._k_q, dens._kx_q, dens._ky_q, False)
        best = min(best, (time.process_time() - t) / solves * 1e3)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bins", default="128,256,512")
    ap.add_argument("--dtype", choices=("float32", "float64"), default="float32", help="the placer's: float32")
    args = ap.parse_args()
    dtype = getattr(torch, args.dtype)
    with placer_threads(1):
        for n in (int(b) for b in args.bins.split(",")):
            dens = ElectroDensity((0.0, 0.0, 1000.0, 700.0), n, n, 1.0, np.zeros((0, 4)), torch.device("cpu"),
                                  dtype)
            rho = torch.rand(n, n, dtype=dtype, generator=torch.Generator().manual_seed(0))
            torch_ms, scipy_ms = solve_ms(dens, rho, False), solve_ms(dens, rho, True)
            print(json.dumps({"bins": n, "dtype": args.dtype, "torch_ms": round(torch_ms, 3),
                              "scipy_ms": round(scipy_ms, 3), "ratio": round(scipy_ms / torch_ms, 3)}))


if __name__ == "__main__":
    main()
