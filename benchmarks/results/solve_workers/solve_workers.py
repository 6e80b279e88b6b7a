"""The CPU Poisson solve: fixed blocks on the Python pool (today's) against scipy's own workers; bits and ms.
# run at 9d10d8a: poisson_cpu was then the fixed blocks on the Python pool ("blocks"); "workers" is the code that replaced it

    python runs/s41/solve_workers.py [--time] [--bins 512,1024]
"""
import argparse
import json
import time

import numpy as np
from scipy import fft

from flow.placer.ops.dct import poisson_cpu


def poisson_workers(rho, k, kx, ky, potential, workers):
    w = max(1, workers)

    def c3(b, axis):
        y = fft.dct(b, type=3, axis=axis, workers=w)
        y += b[:, :1] if axis == 1 else b[:1, :]
        return y

    def s3(b, axis):
        s = np.zeros_like(b)
        if axis == 1:
            s[:, :-1] = b[:, 1:]
        else:
            s[:-1, :] = b[1:, :]
        return fft.dst(s, type=3, axis=axis, workers=w, overwrite_x=True)

    a = fft.dct(fft.dct(rho, type=2, axis=1, workers=w), type=2, axis=0, workers=w)
    ex = s3(c3(a * (kx / 16.0), 1), 0)
    ey = c3(s3(a * (ky / 16.0), 1), 0)
    return ex, ey


ap = argparse.ArgumentParser()
ap.add_argument("--time", action="store_true")
ap.add_argument("--bins", default="512,1024")
a = ap.parse_args()
for n in map(int, a.bins.split(",")):
    rng = np.random.default_rng(0)
    rho = rng.random((n, n), dtype=np.float32)
    k, kx, ky = (rng.random((n, n), dtype=np.float32) for _ in range(3))
    ref = poisson_cpu(rho, k, kx, ky, False, 1)
    row = {"bins": n}
    for t in (1, 2, 3):
        for name, f in (("blocks", poisson_cpu), ("workers", poisson_workers)):
            r = f(rho, k, kx, ky, False, t)
            row[f"{name}_{t}_same"] = all(np.array_equal(x, y) for x, y in zip(r, ref))
            if a.time and t <= 2:
                best = 1e9
                for _ in range(7):
                    s = time.perf_counter()
                    for _ in range(10):
                        f(rho, k, kx, ky, False, t)
                    best = min(best, (time.perf_counter() - s) / 10 * 1e3)
                row[f"{name}_{t}_ms"] = round(best, 2)
    print(json.dumps(row))
