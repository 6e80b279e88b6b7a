"""Fused CPU kernels of the built-in placer (numba).

`kernels="numba"` (PlacerParams) computes the weighted-average wirelength and its gradient in one pass per
net, like DREAMPlace's C++ operator, instead of the torch path's ten gathers and scatters over all pins
(`flow.placer.wirelength.wa_flat`, memory-bound: about a third of the placer's time at 210k cells), and the
density's charge scatter and field gather node by node over each node's stencil instead of per stencil
group (`flow.placer.density.ElectroDensity`; the Poisson solve stays torch's FFT).
Why numba (a dependency): it compiles these loops from Python source at first use (cached on disk), with no
C++ toolchain at install time; the torch path stays the reference (and the only GPU path). Same formula,
same float32 inputs; the per-net and per-node sums run in float64 and in another order, so results agree
with the torch path to float32 rounding, not bit for bit. `PlacerParams.kernels` "auto" (the default)
takes them from 100,000 movable nodes on the CPU.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba
except ImportError:  # the torch path works without it
    numba = None


def available() -> bool:
    return numba is not None


def _wa_flat_grad(allc, slot, off, start, weight, inv, grad, pv, pa, pb):
    """WA of the flat x|y problem: for net k, pins start[k]:start[k+1] at allc[slot] + off; adds
    dWA/dc into `grad` (per slot) and returns (sum of weighted WA, sum of weighted HPWL). pv, pa, pb:
    scratch of the largest net's size (its pin positions and the two exponentials)."""
    val = 0.0
    span = 0.0
    for k in range(len(start) - 1):
        a, b = start[k], start[k + 1]
        m = b - a
        if m < 1:
            continue
        mx = -math.inf
        mn = math.inf
        for t in range(m):
            v = allc[slot[a + t]] + off[a + t]
            pv[t] = v
            mx = max(mx, v)
            mn = min(mn, v)
        sa = 0.0
        sb = 0.0
        xa = 0.0
        xb = 0.0
        for t in range(m):
            v = pv[t]
            ea = math.exp((v - mx) * inv)
            eb = math.exp((mn - v) * inv)
            pa[t] = ea
            pb[t] = eb
            sa += ea
            sb += eb
            xa += v * ea
            xb += v * eb
        wp = xa / sa
        wm = xb / sb
        wk = weight[k]
        val += wk * (wp - wm)
        span += wk * (mx - mn)
        ca = wk / sa
        cb = wk / sb
        for t in range(m):
            v = pv[t]
            grad[slot[a + t]] += pa[t] * ca * (1.0 + (v - wp) * inv) - pb[t] * cb * (1.0 - (v - wm) * inv)
    return val, span


wa_flat_grad = numba.njit(cache=True, nogil=True)(_wa_flat_grad) if numba is not None else None


def scratch(start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's per-net scratch arrays, of the largest net's size."""
    size = int(np.diff(start).max(initial=1))
    return tuple(np.empty(size, dtype=np.float64) for _ in range(3))


def wa_grad(allc: np.ndarray, slot: np.ndarray, off: np.ndarray, start: np.ndarray, weight: np.ndarray,
            gamma: float, work: tuple | None = None) -> tuple[float, np.ndarray, float]:
    """(weighted WA, gradient per slot, weighted HPWL) of the flat x|y problem (see `_wa_flat_grad`);
    `work`: :func:`scratch` of `start`, made here when not given."""
    if wa_flat_grad is None:
        raise RuntimeError("placer kernels 'numba' need numba (a dependency of the package: pip install numba)")
    grad = np.zeros_like(allc)
    pv, pa, pb = scratch(start) if work is None else work
    val, span = wa_flat_grad(allc, slot, off, start, weight, 1.0 / gamma, grad, pv, pa, pb)
    return float(val), grad, float(span)


def _density_scatter(vx, vy, c0x, c0y, sbx, sby, sa, reg, kx, ky, ibx, iby, nbx, nby, pny, buf):
    """Add each node's stretched-box overlap with the bins of its kx x ky stencil into `buf` (the padded
    flat grids of `flow.placer.density.ElectroDensity`; `reg`: its map's offset)."""
    for j in range(len(vx)):
        tx = vx[j] * ibx - c0x[j]
        ty = vy[j] * iby - c0y[j]
        ix = min(max(math.floor(tx), -1.0), nbx)
        iy = min(max(math.floor(ty), -1.0), nby)
        fx, fy = tx - ix, ty - iy
        ex, ey = fx + sbx[j], fy + sby[j]
        base = reg[j] + (int(ix) + 1) * pny + int(iy) + 1
        for a in range(kx[j]):
            ox = min(a + 1.0, ex) - max(a * 1.0, fx)
            if ox <= 0:
                continue
            ox *= sa[j]
            for b in range(ky[j]):
                oy = min(b + 1.0, ey) - max(b * 1.0, fy)
                if oy > 0:
                    buf[base + a * pny + b] += ox * oy


def _density_gather(vx, vy, c0x, c0y, sbx, sby, sa, reg, kx, ky, ibx, iby, nbx, nby, pny, fxb, fyb, gx, gy):
    """Minus the overlap-weighted field over each node's stencil (the density gradient)."""
    for j in range(len(vx)):
        tx = vx[j] * ibx - c0x[j]
        ty = vy[j] * iby - c0y[j]
        ix = min(max(math.floor(tx), -1.0), nbx)
        iy = min(max(math.floor(ty), -1.0), nby)
        fx, fy = tx - ix, ty - iy
        ex, ey = fx + sbx[j], fy + sby[j]
        base = reg[j] + (int(ix) + 1) * pny + int(iy) + 1
        sx = 0.0
        sy = 0.0
        for a in range(kx[j]):
            ox = min(a + 1.0, ex) - max(a * 1.0, fx)
            if ox <= 0:
                continue
            ox *= sa[j]
            for b in range(ky[j]):
                oy = min(b + 1.0, ey) - max(b * 1.0, fy)
                if oy > 0:
                    k = base + a * pny + b
                    sx += ox * oy * fxb[k]
                    sy += ox * oy * fyb[k]
        gx[j] = -sx
        gy[j] = -sy


if numba is not None:
    density_scatter = numba.njit(cache=True, nogil=True)(_density_scatter)
    density_gather = numba.njit(cache=True, nogil=True)(_density_gather)
else:
    density_scatter = density_gather = None


def _ism_cost(m, pn, pw, lox, hix, loy, hiy, pxmin, pxmax, pymin, pymax, first, length, xo, yo, cost):
    """Detailed placement's independent-set matching costs: cost[i, j] = the weighted HPWL of member i's
    nets with i at member slot j of its chunk (slots past the chunk: its first slot), summed over the pin
    pairs k of member m[k] (net pn[k], weight pw[k], pins' extent pxmin..pymax from the cell's corner)
    against the other pins' bbox lox..hiy (`flow.placer.detailed.DetailedPlacer.ism`)."""
    size = cost.shape[1]
    for k in range(len(m)):
        i, f, n, net, w = m[k], first[k], length[k], pn[k], pw[k]
        for j in range(size):
            c = f + j if j < n else f
            sx = max(hix[net], xo[c] + pxmax[k]) - min(lox[net], xo[c] + pxmin[k])
            sy = max(hiy[net], yo[c] + pymax[k]) - min(loy[net], yo[c] + pymin[k])
            cost[i, j] += (sx + sy) * w


ism_cost = numba.njit(cache=True, nogil=True)(_ism_cost) if numba is not None else None


def _luby(g_on, first, prio, alive, chosen, rounds):
    """`flow.placer.detailed._Netlist.independent`'s rounds: pins g_on (group of each grouped pin, in net
    order; nets start at `first`), groups' priorities; updates `alive` and `chosen` in place."""
    n_net = len(first)
    n_pin = len(g_on)
    n_grp = len(prio)
    for _ in range(max(1, rounds)):
        beaten = np.zeros(n_grp, np.bool_)
        for c in range(n_net):
            a = first[c]
            b = first[c + 1] if c + 1 < n_net else n_pin
            mx = -1
            for t in range(a, b):
                if alive[g_on[t]] and prio[g_on[t]] > mx:
                    mx = prio[g_on[t]]
            for t in range(a, b):
                if mx > prio[g_on[t]]:
                    beaten[g_on[t]] = True
        any_alive = False
        for q in range(n_grp):
            if alive[q] and not beaten[q]:
                chosen[q] = True
        touch = np.zeros(n_grp, np.bool_)
        for c in range(n_net):
            a = first[c]
            b = first[c + 1] if c + 1 < n_net else n_pin
            blocked = False
            for t in range(a, b):
                if chosen[g_on[t]]:
                    blocked = True
                    break
            if blocked:
                for t in range(a, b):
                    touch[g_on[t]] = True
        for q in range(n_grp):
            alive[q] = alive[q] and not touch[q] and not chosen[q]
            any_alive = any_alive or alive[q]
        if not any_alive:
            break


luby = numba.njit(cache=True, nogil=True)(_luby) if numba is not None else None
