"""The density operator's Poisson solve on the CPU: scipy.fft's passes (`flow.placer.ops.dct.poisson_cpu`,
the CPU's default) against torch's real FFTs (`Spectral1D`, the GPU's), side by side in one process on one
thread, the least of 10 rounds of 20 solves each (float32, the placer's, unless --dtype). With --threads, the
scipy solve's wall time at each count too (pocketfft's workers), and whether it gives the 1-thread bits.
Prints one JSON line per grid size.

    python benchmarks/solve_bench.py --bins 128,256,512 [--threads 1,2]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from flow.placer.ops.density import ElectroDensity
from flow.placer.threads import placer_threads


def solve(dens: ElectroDensity, rho: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """One field solve, the placer's (both fields, no potential)."""
    return dens._solve(rho, dens._k_q, dens._kx_q, dens._ky_q, False)


def solve_ms(dens: ElectroDensity, rho: torch.Tensor, scipy_passes: bool, rounds: int = 10, solves: int = 20,
             clock=time.process_time) -> float:
    """Least milliseconds per field solve by `clock` (CPU time; wall time for the thread counts)."""
    dens.cpu = scipy_passes
    best = float("inf")
    for _ in range(rounds):
        t = clock()
        for _ in range(solves):
            solve(dens, rho)
        best = min(best, (clock() - t) / solves * 1e3)
    return best


def thread_rows(dens: ElectroDensity, rho: torch.Tensor, counts: list[int]) -> dict:
    """The scipy solve's least wall ms at each thread count, and whether it gives the 1-thread bits."""
    dens.cpu = True
    with placer_threads(1):
        ref = solve(dens, rho)
    row = {}
    for t in counts:
        with placer_threads(t):
            ms = solve_ms(dens, rho, True, rounds=7, solves=10, clock=time.perf_counter)
            row[f"scipy_wall_ms_{t}"] = round(ms, 3)
            row[f"same_bits_{t}"] = all(torch.equal(a, b) for a, b in zip(solve(dens, rho), ref, strict=True))
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bins", default="128,256,512")
    ap.add_argument("--dtype", choices=("float32", "float64"), default="float32", help="the placer's: float32")
    ap.add_argument("--threads", default="", help="comma-separated thread counts for the scipy solve's wall time")
    args = ap.parse_args()
    counts = [int(t) for t in args.threads.split(",") if t.strip()]
    dtype = getattr(torch, args.dtype)
    with placer_threads(1):
        for n in (int(b) for b in args.bins.split(",")):
            dens = ElectroDensity((0.0, 0.0, 1000.0, 700.0), n, n, 1.0, np.zeros((0, 4)), torch.device("cpu"),
                                  dtype)
            rho = torch.rand(n, n, dtype=dtype, generator=torch.Generator().manual_seed(0))
            torch_ms, scipy_ms = solve_ms(dens, rho, False), solve_ms(dens, rho, True)
            row = {"bins": n, "dtype": args.dtype, "torch_ms": round(torch_ms, 3), "scipy_ms": round(scipy_ms, 3),
                   "ratio": round(scipy_ms / torch_ms, 3)}
            print(json.dumps({**row, **thread_rows(dens, rho, counts)}))


if __name__ == "__main__":
    main()
