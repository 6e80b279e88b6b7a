"""What a second thread can give on this machine at best: one trivially parallel numba loop (an exponential
per element, 64 independent chunks, no shared writes) timed at 1 and N threads, best of 5 rounds each.

    python benchmarks/thread_ceiling.py [--threads 2] [--json OUT.json]

The placer's threaded kernels cannot beat this ratio; on a machine whose cores share a physical core (or a
CPU quota) it is far from 1/N.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numba
import numpy as np


@numba.njit(parallel=True, cache=True)
def _exp_sum(a: np.ndarray, out: np.ndarray) -> None:
    n = len(a) // len(out)
    for c in numba.prange(len(out)):
        s = 0.0
        for i in range(c * n, (c + 1) * n):
            s += math.exp(a[i] * 1e-3)
        out[c] = s


def best_ms(a: np.ndarray, out: np.ndarray, threads: int, rounds: int = 5) -> float:
    numba.set_num_threads(threads)
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        _exp_sum(a, out)
        times.append(time.perf_counter() - t)
    return round(min(times) * 1000, 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=min(2, numba.config.NUMBA_NUM_THREADS))
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    x = np.random.default_rng(0).random(20_000_000)
    out = np.empty(64)
    _exp_sum(x, out)
    one, many = best_ms(x, out, 1), best_ms(x, out, a.threads)
    res = {"threads": a.threads, "ms_1": one, "ms_n": many, "wall_ratio": round(many / one, 3),
           "speedup": round(one / many, 2)}
    print(json.dumps(res))
    if a.json:
        with open(a.json, "w") as f:
            f.write(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
