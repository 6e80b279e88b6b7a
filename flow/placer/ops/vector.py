"""Global placement's per-node vector arithmetic: Nesterov's two points and the preconditioned gradient.

torch runs these on one thread inside a seed (flow.placer.threads), so at 210k cells and 150k fillers they
were a serial tenth of every gradient evaluation (about 10 ms of 155 on the adaptec1-like design). The
numba kernels run each on the placer's threads, element by element (no sum, so the same bits at every
thread count), and compute what torch computes, bit for bit: float32 products and sums one operation at a
time, and ``torch.add(a, b, alpha=s)``'s fused multiply-add as one float64 sum rounded to float32 (the
float32 product is exact in float64). tests/placer/test_vector.py holds both backends to the same bits.
The torch versions are the reference and the GPU path.
"""

from __future__ import annotations

import numpy as np
import torch

from flow.placer.ops.jit import kernel, prange


def _clip(a, lo, hi):
    """torch.minimum(torch.maximum(a, lo), hi) of one element (a NaN stays NaN)."""
    if a < lo:
        a = lo
    if a > hi:
        a = hi
    return a


_clip_c = kernel(_clip, inline=True)


def _nesterov_points(v, g, u, alpha, coef, lo, hi, u_new, v_new):
    """u_new = clip(v - alpha g), v_new = clip(u_new + coef (u_new - u)), element by element (flat arrays)."""
    for i in prange(len(v)):
        a = _clip_c(v[i] - alpha * g[i], lo[i], hi[i])
        u_new[i] = a
        v_new[i] = _clip_c(a + coef * (a - u[i]), lo[i], hi[i])


nesterov_points_numba = kernel(_nesterov_points, parallel=True)


def nesterov_points_torch(v: torch.Tensor, g: torch.Tensor, u: torch.Tensor, alpha: float, coef: float,
                          lo: torch.Tensor, hi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Nesterov's next iterate and look-ahead point, projected into [lo, hi] (the reference, any device)."""
    u_new = torch.minimum(torch.maximum(v - alpha * g, lo), hi)
    v_new = torch.minimum(torch.maximum(u_new + coef * (u_new - u), lo), hi)
    return u_new, v_new


def nesterov_points(v: torch.Tensor, g: torch.Tensor, u: torch.Tensor, alpha: float, coef: float,
                    lo: torch.Tensor, hi: torch.Tensor, backend: str) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`nesterov_points_torch` on `backend` ("numba": CPU float32 or float64 tensors)."""
    if backend != "numba":
        return nesterov_points_torch(v, g, u, alpha, coef, lo, hi)
    u_new = torch.empty(v.shape, dtype=v.dtype)  # contiguous: the kernel writes through flat views
    v_new = torch.empty(v.shape, dtype=v.dtype)
    s = np.dtype(str(v.dtype).removeprefix("torch.")).type
    nesterov_points_numba(_flat(v), _flat(g), _flat(u), s(alpha), s(coef), _flat(lo), _flat(hi), _flat(u_new),
                          _flat(v_new))
    return u_new, v_new


def _precondition(gd, gwx, gwy, pins, pre_area, lam, n_mov, out):
    """out = (lam gd + [gwx; gwy] on the first n_mov) / max(pins + lam pre_area, 1), per node (gd, out:
    [2, N]; out may be gd)."""
    lam64 = np.float64(lam)
    for i in prange(gd.shape[1]):
        p = np.float32(np.float64(pins[i]) + lam64 * np.float64(pre_area[i]))
        if p < 1.0:
            p = np.float32(1.0)
        gx = gd[0, i] * lam
        gy = gd[1, i] * lam
        if i < n_mov:
            gx += gwx[i]
            gy += gwy[i]
        out[0, i] = gx / p
        out[1, i] = gy / p


precondition_numba = kernel(_precondition, parallel=True)


def precondition_torch(gd: torch.Tensor, gwx: torch.Tensor, gwy: torch.Tensor, pins: torch.Tensor,
                       pre_area: torch.Tensor, lam: float) -> torch.Tensor:
    """The Jacobi-preconditioned gradient (lam dD + dWL) / max(pins + lam a, 1); overwrites gd (the
    reference, any device)."""
    n = len(gwx)
    g = gd.mul_(lam)
    g[0, :n] += gwx
    g[1, :n] += gwy
    pre = torch.add(pins, pre_area, alpha=lam).clamp_(min=1.0)
    return g.div_(pre)


def precondition(gd: torch.Tensor, gwx: torch.Tensor, gwy: torch.Tensor, pins: torch.Tensor,
                 pre_area: torch.Tensor, lam: float, backend: str) -> torch.Tensor:
    """:func:`precondition_torch` on `backend` (both overwrite gd and return it)."""
    if backend != "numba" or gd.dtype != torch.float32 or not gd.is_contiguous():
        return precondition_torch(gd, gwx, gwy, pins, pre_area, lam)
    g = gd.numpy()
    precondition_numba(g, gwx.numpy(), gwy.numpy(), pins.numpy(), pre_area.numpy(), np.float32(lam), len(gwx), g)
    return gd


def _flat(t: torch.Tensor) -> np.ndarray:
    """A CPU tensor as a flat numpy array: a view of a contiguous one (the kernels' outputs are), else a
    contiguous copy (an input only)."""
    return t.contiguous().numpy().reshape(-1)
