"""Electrostatic density (ePlace): charges on a bin grid, Poisson solved spectrally with torch.fft.

Movable nodes narrower than sqrt(2) bins are stretched to sqrt(2) bins with their area preserved.
Fixed objects inside the core are pre-accumulated (exact overlap) as obstacles. The field is the
negative gradient of the potential; the density gradient of a node is minus its charge-weighted
field, gathered with the same overlap stencil that scattered its charge.
"""

from __future__ import annotations

import math

import numpy as np
import torch

SQRT2 = math.sqrt(2.0)


def _dct(x: torch.Tensor) -> torch.Tensor:
    """DCT-II along the last dim: X_u = sum_i x_i cos(pi u (2i+1) / 2N)."""
    n = x.shape[-1]
    f = torch.fft.fft(x, n=2 * n)[..., :n]
    k = torch.arange(n, device=x.device, dtype=x.dtype)
    w = torch.polar(torch.ones_like(k), -math.pi * k / (2 * n))
    return (f * w).real


def _synth(a: torch.Tensor, sine: bool) -> torch.Tensor:
    """y_i = sum_u a_u cos (or sin) (pi u (2i+1) / 2N) along the last dim."""
    n = a.shape[-1]
    k = torch.arange(n, device=a.device, dtype=a.dtype)
    z = a * torch.polar(torch.ones_like(k), math.pi * k / (2 * n))
    y = torch.fft.ifft(z, n=2 * n)[..., :n] * (2 * n)
    return y.imag if sine else y.real


def auto_bins(n_movable: int) -> int:
    """Power of two nearest 2 sqrt(n), 16 to 512 (1024 above 400K nodes): 256 for the ICCAD04
    designs, 512 for adaptec1, as DREAMPlace's test settings."""
    b = 2 ** round(math.log2(max(2.0 * math.sqrt(max(n_movable, 1)), 1.0)))
    return int(min(max(b, 16), 512 if n_movable <= 400_000 else 1024))


class ElectroDensity:
    """Bin grid over the core with fixed obstacles; density energy, gradient and overflow."""

    def __init__(self, core, nbx: int, nby: int, target: float, fixed_boxes: np.ndarray,
                 device: torch.device, dtype: torch.dtype):
        self.xl, self.yl, self.xh, self.yh = (float(v) for v in core)
        self.nbx, self.nby = nbx, nby
        self.bw = (self.xh - self.xl) / nbx
        self.bh = (self.yh - self.yl) / nby
        self.target = target
        self.device, self.dtype = device, dtype
        self.bin_area = self.bw * self.bh
        self.fixed_map = self._exact_map(fixed_boxes)
        cap = self.bin_area * target - self.fixed_map * target
        self.capacity = torch.as_tensor(cap, dtype=dtype, device=device)
        self.fixed_t = torch.as_tensor(self.fixed_map * target, dtype=dtype, device=device)
        u = torch.arange(nbx, device=device, dtype=torch.float64)
        v = torch.arange(nby, device=device, dtype=torch.float64)
        wu = (math.pi * u / (self.xh - self.xl)).unsqueeze(1)
        wv = (math.pi * v / (self.yh - self.yl)).unsqueeze(0)
        den = wu**2 + wv**2
        den[0, 0] = 1.0
        inv = 1.0 / den
        inv[0, 0] = 0.0
        cu = torch.full((nbx,), 2.0, dtype=torch.float64, device=device)
        cu[0] = 1.0
        cv = torch.full((nby,), 2.0, dtype=torch.float64, device=device)
        cv[0] = 1.0
        norm = (cu.unsqueeze(1) * cv.unsqueeze(0)) / (nbx * nby)
        self.k_psi = (norm * inv).to(dtype)
        self.wu, self.wv = wu.to(dtype), wv.to(dtype)
        # up to 512 bins a side, dense DCT matrices (BLAS) beat the FFT on the CPU
        self.dense = max(nbx, nby) <= 512
        if self.dense:
            def mats(n):
                k = torch.arange(n, dtype=torch.float64, device=device)
                ang = math.pi * k.view(-1, 1) * (2 * k.view(1, -1) + 1) / (2 * n)
                return torch.cos(ang).to(dtype), torch.sin(ang).to(dtype)

            self.cx, self.sx = mats(nbx)
            self.cy, self.sy = mats(nby)
        self.groups: list = []

    # ----- maps --------------------------------------------------------------------------------
    def _exact_map(self, boxes: np.ndarray) -> np.ndarray:
        """Exact overlap area of boxes (k x 4: xl, yl, xh, yh) with every bin (numpy, float64)."""
        m = np.zeros((self.nbx, self.nby))
        if len(boxes) == 0:
            return m
        b = np.asarray(boxes, float).copy()
        b[:, 0] = np.clip(b[:, 0], self.xl, self.xh)
        b[:, 2] = np.clip(b[:, 2], self.xl, self.xh)
        b[:, 1] = np.clip(b[:, 1], self.yl, self.yh)
        b[:, 3] = np.clip(b[:, 3], self.yl, self.yh)
        b = b[(b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])]
        ex = self.xl + self.bw * np.arange(self.nbx + 1)
        ey = self.yl + self.bh * np.arange(self.nby + 1)
        for x0, y0, x1, y1 in b:  # one vectorised outer product per fixed object (macros: few)
            i0, i1 = int((x0 - self.xl) // self.bw), min(self.nbx, int(math.ceil((x1 - self.xl) / self.bw)))
            j0, j1 = int((y0 - self.yl) // self.bh), min(self.nby, int(math.ceil((y1 - self.yl) / self.bh)))
            ox = np.clip(np.minimum(ex[i0 + 1 : i1 + 1], x1) - np.maximum(ex[i0:i1], x0), 0, None)
            oy = np.clip(np.minimum(ey[j0 + 1 : j1 + 1], y1) - np.maximum(ey[j0:j1], y0), 0, None)
            m[i0:i1, j0:j1] += np.outer(ox, oy)
        return np.minimum(m, self.bin_area)

    def set_nodes(self, w: torch.Tensor, h: torch.Tensor, n_real: int | None = None) -> None:
        """Stretched sizes, charge scales and stencil groups (by bins spanned) of the density nodes;
        nodes from `n_real` on are fillers (kept in groups of their own)."""
        sw = torch.clamp(w, min=SQRT2 * self.bw)
        sh = torch.clamp(h, min=SQRT2 * self.bh)
        self.sw, self.sh = sw, sh
        self.scale = (w * h) / (sw * sh)
        kx = torch.ceil(sw / self.bw).long() + 1
        ky = torch.ceil(sh / self.bh).long() + 1
        kx = torch.where(kx > 4, 2 ** torch.ceil(torch.log2(kx.double())).long(), kx).clamp(max=self.nbx)
        ky = torch.where(ky > 4, 2 ** torch.ceil(torch.log2(ky.double())).long(), ky).clamp(max=self.nby)
        n_real = len(w) if n_real is None else n_real
        filler = (torch.arange(len(w), device=w.device) >= n_real).long()
        key = (filler * 10**10 + kx * 100000 + ky).cpu().numpy()
        self.groups = []
        for k in np.unique(key):
            idx = torch.as_tensor(np.flatnonzero(key == k), device=self.device)
            self.groups.append((idx, int(k % 10**10 // 100000), int(k % 100000), bool(k >= 10**10)))
        self._per_group = {id(g[0]): (self.sw[g[0]], self.sh[g[0]], self.scale[g[0]].view(-1, 1, 1))
                           for g in self.groups}

    def _stencil(self, cx, cy, idx, kx, ky):
        """Flat bin ids and overlap areas (n x kx x ky) of nodes `idx`."""
        pg = self._per_group.get(id(idx))
        sw, sh, sc = pg if pg is not None else (self.sw[idx], self.sh[idx], self.scale[idx].view(-1, 1, 1))
        lx = torch.index_select(cx, 0, idx) - 0.5 * sw
        ly = torch.index_select(cy, 0, idx) - 0.5 * sh
        ix0 = torch.floor((lx - self.xl) / self.bw).long()
        iy0 = torch.floor((ly - self.yl) / self.bh).long()
        ix = ix0.unsqueeze(1) + torch.arange(kx, device=self.device)
        iy = iy0.unsqueeze(1) + torch.arange(ky, device=self.device)
        bxl = self.xl + ix.to(cx.dtype) * self.bw
        byl = self.yl + iy.to(cx.dtype) * self.bh
        ox = (torch.minimum(bxl + self.bw, (lx + sw).unsqueeze(1)) - torch.maximum(bxl, lx.unsqueeze(1))).clamp(min=0)
        oy = (torch.minimum(byl + self.bh, (ly + sh).unsqueeze(1)) - torch.maximum(byl, ly.unsqueeze(1))).clamp(min=0)
        okx = (ix >= 0) & (ix < self.nbx)
        oky = (iy >= 0) & (iy < self.nby)
        ox = ox * okx
        oy = oy * oky
        ov = ox.unsqueeze(2) * oy.unsqueeze(1) * sc
        flat = ix.clamp(0, self.nbx - 1).unsqueeze(2) * self.nby + iy.clamp(0, self.nby - 1).unsqueeze(1)
        return flat, ov

    def charge_map(self, cx: torch.Tensor, cy: torch.Tensor, upto: int | None = None) -> torch.Tensor:
        """Movable (and filler) area per bin; `upto` limits to the first nodes (no fillers)."""
        m = torch.zeros(self.nbx * self.nby, dtype=cx.dtype, device=self.device)
        for idx, kx, ky, _ in self.groups:
            if upto is not None:
                idx = idx[idx < upto]
                if len(idx) == 0:
                    continue
            flat, ov = self._stencil(cx, cy, idx, kx, ky)
            m.index_add_(0, flat.reshape(-1), ov.reshape(-1))
        return m.view(self.nbx, self.nby)

    # ----- Poisson ------------------------------------------------------------------------------
    def solve(self, rho: torch.Tensor, potential: bool = False):
        """(field_x, field_y[, potential]) of a density map (area per bin / bin area).

        b = a / (wu^2 + wv^2); ex = S_x[wu C_y b], ey = S_y[wv C_x b]: four 1-D passes."""
        if self.dense:
            b = (self.cx @ rho @ self.cy.T) * self.k_psi
            cyb = b @ self.cy  # [u, j]
            cxb = self.cx.T @ b  # [i, v]
            ex = self.sx.T @ (cyb * self.wu)
            ey = (cxb * self.wv) @ self.sy
            if potential:
                return ex, ey, self.cx.T @ cyb
            return ex, ey
        a = _dct(_dct(rho).transpose(0, 1)).transpose(0, 1)
        b = a * self.k_psi
        cyb = _synth(b, False)  # along y
        cxb = _synth(b.transpose(0, 1), False)  # along x, (nby, nbx)
        ex = _synth((cyb * self.wu).transpose(0, 1), True).transpose(0, 1)
        ey = _synth((cxb * self.wv.transpose(0, 1)).transpose(0, 1), True)
        if potential:
            return ex, ey, _synth(cyb.transpose(0, 1), False).transpose(0, 1)
        return ex, ey

    def energy_grad(self, cx: torch.Tensor, cy: torch.Tensor, energy: bool = False):
        """(energy or None, dD/dcx, dD/dcy, map of the non-filler nodes)."""
        nb = self.nbx * self.nby
        m_real = torch.zeros(nb, dtype=cx.dtype, device=self.device)
        m_fill = torch.zeros(nb, dtype=cx.dtype, device=self.device)
        st = []
        for idx, kx, ky, fill in self.groups:
            flat, ov = self._stencil(cx, cy, idx, kx, ky)
            (m_fill if fill else m_real).index_add_(0, flat.reshape(-1), ov.reshape(-1))
            st.append((idx, flat, ov))
        q = (m_real + m_fill).view(self.nbx, self.nby) + self.fixed_t
        res = self.solve(q / self.bin_area, potential=energy)
        ex, ey = res[0], res[1]
        e = 0.5 * float((q * res[2]).sum()) if energy else None
        gx = torch.empty_like(cx)
        gy = torch.empty_like(cy)
        fx, fy = ex.reshape(-1), ey.reshape(-1)
        for idx, flat, ov in st:
            fl = flat.reshape(-1)
            gx[idx] = -(ov * torch.index_select(fx, 0, fl).view_as(ov)).sum((1, 2))
            gy[idx] = -(ov * torch.index_select(fy, 0, fl).view_as(ov)).sum((1, 2))
        return e, gx, gy, m_real.view(self.nbx, self.nby)

    def overflow(self, real_map: torch.Tensor, real_area: float) -> float:
        """Sum over bins of the movable area above the free capacity, over the movable area."""
        return float((real_map - self.capacity).clamp(min=0).sum()) / max(real_area, 1e-12)
