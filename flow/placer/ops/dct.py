"""The spectral transforms of the density operator's Poisson solve: DCT-II and the cosine and sine
syntheses, on the CPU by scipy.fft's DCT-II / DCT-III / DST-III (pocketfft, :func:`poisson_cpu`),
elsewhere by one torch real FFT of length n each along the last dim (Makhoul, :class:`Spectral1D`); their
reference versions by complex FFTs of length 2n (tests/placer/test_operators.py holds them to the dense
matrices); `row_blocks` runs a torch pass on fixed blocks of lines on the placer's threads."""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch

# the blocks of rows a transform pass is cut into, whatever the thread count: each block is transformed by
# one torch thread, so the bits do not depend on how many threads share the blocks (torch's own threads
# would not do: MKL's FFT on 3 threads differs from 1 thread in the last bit)
ROW_BLOCKS = 4
# a block of fewer elements runs inline: at 256 x 256 bins the pool's hand-off cost more than it saved
# (solve 3.9 ms inline, 6.1 ms on 2 threads; 512 x 512: 15.6 / 13.8 ms; 1024: 77.6 / 51.7 ms; 2-core machine)
POOL_MIN_BLOCK = 65536
_POOLS: dict[int, ThreadPoolExecutor] = {}


def row_blocks(fn: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor, workers: int) -> torch.Tensor:
    """fn (a transform along the last dim) of x, computed on ROW_BLOCKS blocks of x's rows (dim -2) by
    `workers` threads (torch releases the GIL inside an operator), the blocks put back in order; inline
    on one worker and for small blocks. Off the CPU: fn(x), whole (no host threads to share)."""
    if x.device.type != "cpu":
        return fn(x)
    blocks = torch.tensor_split(x, ROW_BLOCKS, dim=-2)
    if workers <= 1 or blocks[0].numel() < POOL_MIN_BLOCK:
        return torch.cat([fn(b) for b in blocks], dim=-2)
    return torch.cat(list(_pool(workers).map(fn, blocks)), dim=-2)


def _pool(workers: int) -> ThreadPoolExecutor:
    """The transform passes' pool of ``workers`` threads (made once per count)."""
    pool = _POOLS.get(workers)
    if pool is None:
        pool = _POOLS[workers] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="flow-fft")
    return pool


def _dct(x: torch.Tensor) -> torch.Tensor:
    """DCT-II along the last dim: X_u = sum_i x_i cos(pi u (2i+1) / 2N) (reference version)."""
    n = x.shape[-1]
    f = torch.fft.fft(x, n=2 * n)[..., :n]
    k = torch.arange(n, device=x.device, dtype=x.dtype)
    w = torch.polar(torch.ones_like(k), -math.pi * k / (2 * n))
    return (f * w).real


def _synth(a: torch.Tensor, sine: bool) -> torch.Tensor:
    """y_i = sum_u a_u cos (or sin) (pi u (2i+1) / 2N) along the last dim (reference version)."""
    n = a.shape[-1]
    k = torch.arange(n, device=a.device, dtype=a.dtype)
    z = a * torch.polar(torch.ones_like(k), math.pi * k / (2 * n))
    y = torch.fft.ifft(z, n=2 * n)[..., :n] * (2 * n)
    return y.imag if sine else y.real


class Spectral1D:
    """DCT-II, cosine and sine synthesis along the last dim of length n (even) by one real FFT of
    length n each (Makhoul): v = x reordered (even samples, then odd ones reversed)."""

    def __init__(self, n: int, device: torch.device, dtype: torch.dtype):
        if n % 2:
            raise ValueError("Spectral1D needs an even length")
        self.n, self.h = n, n // 2
        cd = torch.complex128 if dtype == torch.float64 else torch.complex64
        k = torch.arange(self.h + 1, dtype=torch.float64, device=device)
        self.tw_f = torch.polar(torch.ones_like(k), -math.pi * k / (2 * n)).to(cd)
        tb = torch.polar(torch.ones_like(k), math.pi * k / (2 * n)) * (n / 2)
        tb[0] = tb[0] * 2
        self.tw_b = tb.to(cd)
        self.perm = torch.cat([torch.arange(0, n, 2, device=device), torch.arange(n - 1, 0, -2, device=device)])
        self.iperm = torch.argsort(self.perm)
        self.alt = torch.tensor([1.0, -1.0], dtype=dtype, device=device).repeat(self.h)

    def dct(self, x: torch.Tensor) -> torch.Tensor:
        """X_u = sum_i x_i cos(pi u (2i+1) / 2n)."""
        z = torch.fft.rfft(x.index_select(-1, self.perm)) * self.tw_f
        return torch.cat([z.real, z.imag[..., 1 : self.h].flip(-1).neg()], -1)

    def _from_w(self, re: torch.Tensor, im: torch.Tensor) -> torch.Tensor:
        v = torch.fft.irfft(torch.complex(re, im) * self.tw_b, n=self.n)
        return v.index_select(-1, self.iperm)

    def cos_synth(self, a: torch.Tensor) -> torch.Tensor:
        """y_i = sum_u a_u cos(pi u (2i+1) / 2n)."""
        h = self.h
        im = torch.cat([torch.zeros_like(a[..., :1]), a[..., h:].flip(-1).neg()], -1)
        return self._from_w(a[..., : h + 1].contiguous(), im)

    def sin_synth(self, a: torch.Tensor) -> torch.Tensor:
        """y_i = sum_u a_u sin(pi u (2i+1) / 2n) = (-1)^i cos_synth(b), b_0 = 0, b_u = a_{n-u}."""
        h = self.h
        z = torch.zeros_like(a[..., :1])
        re = torch.cat([z, a[..., h:].flip(-1)], -1)
        im = torch.cat([z, a[..., 1 : h + 1].neg()], -1)
        return self._from_w(re, im) * self.alt


def poisson_cpu(rho: np.ndarray, k: np.ndarray, kx: np.ndarray, ky: np.ndarray, potential: bool,
                workers: int) -> tuple[np.ndarray, ...]:
    """The density solve on the CPU by scipy.fft (pocketfft): a = DCT_x DCT_y rho, then ex = S_x C_y (a kx),
    ey = C_x S_y (a ky) (and C_x C_y (a k)), with C the cosine synthesis (DCT-III + a_0) / 2 and S the
    sine synthesis DST-III(a_1 .. a_{n-1}, 0) / 2; scipy's DCT-II is twice :meth:`Spectral1D.dct`, so the
    six halvings are one 1/16 on the weights (``k``, ``kx``, ``ky`` come with it: the callers' tables are
    stored so). Every pass on ``workers`` of pocketfft's own threads, which share the lines of the pass; each
    line is transformed alone (in SIMD groups of lines, the same arithmetic per lane), so the bits are the
    same at every count (tests/placer/test_threads.py, 512 x 512 on 1, 2 and 3 threads). One thread, 2-core
    machine, float32: 0.20 / 0.26 / 0.32x :class:`Spectral1D`'s time at 128 / 256 / 512 bins square
    (benchmarks/solve_bench.py)."""
    from scipy import fft

    w = max(1, int(workers))

    def dct2(b, axis):
        return fft.dct(b, type=2, axis=axis, workers=w)

    def cos3(b, axis):
        y = fft.dct(b, type=3, axis=axis, workers=w)
        y += b[:, :1] if axis == 1 else b[:1, :]
        return y

    def sin3(b, axis):
        s = np.zeros_like(b)
        if axis == 1:
            s[:, :-1] = b[:, 1:]
        else:
            s[:-1, :] = b[1:, :]
        return fft.dst(s, type=3, axis=axis, workers=w, overwrite_x=True)

    a = dct2(dct2(rho, 1), 0)
    ex = sin3(cos3(a * kx, 1), 0)
    ey = cos3(sin3(a * ky, 1), 0)
    if potential:
        return ex, ey, cos3(cos3(a * k, 1), 0)
    return ex, ey
