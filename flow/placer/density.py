"""Electrostatic density (ePlace): charges on a bin grid, Poisson solved spectrally.

Movable nodes narrower than sqrt(2) bins are stretched to sqrt(2) bins with their area preserved.
Fixed objects inside the core are pre-accumulated (exact overlap) as obstacles. The field is the
negative gradient of the potential; the density gradient of a node is minus its charge-weighted
field, gathered with the same overlap stencil that scattered its charge.

The charges are scattered into a grid padded by one bin on each side (the part of a stretched node
outside the core lands in the padding and is dropped), so the stencil needs no bounds masks; the
Poisson solve uses length-N real FFTs (Makhoul's reordering) for the DCT / DST passes.
"""

from __future__ import annotations

import math

import numpy as np
import torch

SQRT2 = math.sqrt(2.0)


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


def auto_bins(n_movable: int) -> int:
    """Power of two nearest 2 sqrt(n), 16 to 512 (1024 above 400K nodes): 256 for the ICCAD04
    designs, 512 for adaptec1, as DREAMPlace's test settings."""
    b = 2 ** round(math.log2(max(2.0 * math.sqrt(max(n_movable, 1)), 1.0)))
    return int(min(max(b, 16), 512 if n_movable <= 400_000 else 1024))


class _Group:
    """Nodes sharing a stencil of kx x ky bins, with their per-node constants."""

    __slots__ = ("idx", "kx", "ky", "c0", "size", "sa", "base0", "off", "ar0x", "ar1x", "ar0y", "ar1y", "n")


class ElectroDensity:
    """Bin grid over the core with fixed obstacles; density energy, gradient and overflow."""

    def __init__(self, core, nbx: int, nby: int, target: float, fixed_boxes: np.ndarray,
                 device: torch.device, dtype: torch.dtype, kernel: str = "torch"):
        self.kernel = kernel  # "numba": the stencils' scatter and gather by flow.placer.kernels (CPU)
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
        # solve weights with the 1/bin_area of the charge map folded in
        self._k_q = self.k_psi / self.bin_area
        self._kx_q = self._k_q * self.wu
        self._ky_q = self._k_q * self.wv
        # small grids (or odd sizes): dense DCT matrices (BLAS); else real FFTs of length n
        self.dense = max(nbx, nby) <= 64 or nbx % 2 == 1 or nby % 2 == 1
        k = torch.arange(max(nbx, nby), dtype=torch.float64, device=device)

        def mats(n):
            ang = math.pi * k[:n].view(-1, 1) * (2 * k[:n].view(1, -1) + 1) / (2 * n)
            return torch.cos(ang).to(dtype), torch.sin(ang).to(dtype)

        self.cx, self.sx = mats(nbx)
        self.cy, self.sy = mats(nby)
        if nbx % 2 == 0 and nby % 2 == 0:
            self.fx = Spectral1D(nbx, device, dtype)
            self.fy = Spectral1D(nby, device, dtype)
        # padded grid: one bin on each side; flat index = (ix + 1) * pny + (iy + 1)
        self.pnx, self.pny = nbx + 2, nby + 2
        self.groups: list = []
        self._g: list[_Group] = []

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
        nodes from `n_real` on are fillers (their charge goes to a map of its own)."""
        dev, dt = self.device, self.dtype
        sw = torch.clamp(w, min=SQRT2 * self.bw)
        sh = torch.clamp(h, min=SQRT2 * self.bh)
        self.sw, self.sh = sw, sh
        self.scale = (w * h) / (sw * sh)
        n = len(w)
        n_real = n if n_real is None else n_real
        self.n_nodes = n
        kx = torch.ceil(sw / self.bw).long() + 1
        ky = torch.ceil(sh / self.bh).long() + 1
        kx = torch.where(kx > 4, 2 ** torch.ceil(torch.log2(kx.double())).long(), kx).clamp(max=self.pnx)
        ky = torch.where(ky > 4, 2 ** torch.ceil(torch.log2(ky.double())).long(), ky).clamp(max=self.pny)
        filler = (torch.arange(n, device=w.device) >= n_real)
        # one region per map (movable nodes, fillers): padded grid plus slack for the stencils
        kmx, kmy = int(kx.max()) if n else 1, int(ky.max()) if n else 1
        self.np_ = self.pnx * self.pny
        self.region = self.np_ + kmx * self.pny + kmy
        key = (kx * 100000 + ky).cpu().numpy()
        fill_np = filler.cpu().numpy()
        self.groups = []
        self._g = []
        swb = (sw / self.bw).to(dt)
        shb = (sh / self.bh).to(dt)
        for k in np.unique(key):
            sel = np.flatnonzero(key == k)
            idx = torch.as_tensor(sel, device=dev)
            g = _Group()
            g.idx, g.kx, g.ky, g.n = idx, int(k // 100000), int(k % 100000), len(sel)
            sb = torch.stack([swb[idx], shb[idx]])  # stretched size in bins
            origin = torch.tensor([[self.xl / self.bw], [self.yl / self.bh]], dtype=torch.float64, device=dev)
            g.c0 = (origin + 0.5 * sb.double()).to(dt)  # t = c / bin - c0: lower-left in bins
            g.size = sb
            g.sa = ((w[idx] * h[idx]).double() / (sb[0].double() * sb[1].double())).to(dt)
            reg = torch.as_tensor(fill_np[sel].astype(np.float64) * self.region, device=dev)
            g.base0 = (reg + self.pny + 1).to(dt) if self.region < 2**24 else (reg + self.pny + 1)
            a = torch.arange(g.kx, device=dev)
            b = torch.arange(g.ky, device=dev)
            g.off = (a.view(-1, 1) * self.pny + b.view(1, -1)).view(-1, 1)
            g.ar0x, g.ar1x = a.to(dt).view(-1, 1), (a + 1).to(dt).view(-1, 1)
            g.ar0y, g.ar1y = b.to(dt).view(-1, 1), (b + 1).to(dt).view(-1, 1)
            self._g.append(g)
            self.groups.append((idx, g.kx, g.ky, bool(fill_np[sel[0]])))
        if self.kernel == "numba":
            from flow.placer.kernels import origin_scratch

            self._nodes = self._node_arrays(swb, shb, w, h, kx, ky, fill_np)
            self._origins = origin_scratch(n)

    def _node_arrays(self, swb, shb, w, h, kx, ky, fill_np) -> tuple:
        """Per-node constants of the numba kernels (the groups' constants, node by node)."""
        origin = np.array([self.xl / self.bw, self.yl / self.bh])
        sbx, sby = swb.cpu().numpy(), shb.cpu().numpy()
        dt = sbx.dtype
        c0x = (origin[0] + 0.5 * sbx.astype(np.float64)).astype(dt)
        c0y = (origin[1] + 0.5 * sby.astype(np.float64)).astype(dt)
        sa = ((w * h).double().cpu().numpy() / (sbx.astype(np.float64) * sby.astype(np.float64))).astype(dt)
        reg = fill_np.astype(np.int64) * self.region
        return (c0x, c0y, sbx, sby, sa, reg, kx.cpu().numpy().astype(np.int64), ky.cpu().numpy().astype(np.int64),
                1.0 / self.bw, 1.0 / self.bh, float(self.nbx), float(self.nby), self.pny)

    def _stencil(self, v: torch.Tensor, g: _Group):
        """Flat padded-bin ids (kx*ky x n) and charges (kx*ky x n) of group `g` at centres v (2 x N).
        Component-major layout (the node index innermost) keeps every broadcast vectorised."""
        c = v.index_select(1, g.idx)
        t = torch.addcmul(-g.c0, c, self._inv_b(c))
        i0 = torch.floor(t)
        i0[0].clamp_(-1.0, float(self.nbx))
        i0[1].clamp_(-1.0, float(self.nby))
        f = t - i0
        e = f + g.size
        ox = (torch.minimum(g.ar1x, e[0]) - torch.maximum(g.ar0x, f[0])).clamp_(min=0) * g.sa
        oy = (torch.minimum(g.ar1y, e[1]) - torch.maximum(g.ar0y, f[1])).clamp_(min=0)
        ov = (ox.unsqueeze(1) * oy.unsqueeze(0)).view(-1, g.n)
        base = torch.addcmul(g.base0 + i0[1].to(g.base0.dtype), i0[0].to(g.base0.dtype), self._pny_t(g.base0))
        flat = base.long() + g.off
        return flat, ov

    def _inv_b(self, c: torch.Tensor) -> torch.Tensor:
        ib = getattr(self, "_ib", None)
        if ib is None or ib.dtype != c.dtype:
            ib = torch.tensor([[1.0 / self.bw], [1.0 / self.bh]], dtype=c.dtype, device=self.device)
            self._ib = ib
        return ib

    def _pny_t(self, like: torch.Tensor) -> torch.Tensor:
        return torch.tensor(float(self.pny), dtype=like.dtype, device=self.device)

    def _interior(self, buf: torch.Tensor, region: int) -> torch.Tensor:
        s = region * self.region
        return buf[s : s + self.np_].view(self.pnx, self.pny)[1:-1, 1:-1]

    def charge_map(self, cx: torch.Tensor, cy: torch.Tensor, upto: int | None = None) -> torch.Tensor:
        """Movable (and filler) area per bin; `upto` limits to the first nodes (no fillers)."""
        v = torch.stack([cx, cy])
        buf = torch.zeros(2 * self.region, dtype=cx.dtype, device=self.device)
        for g in self._g:
            flat, ov = self._stencil(v, g)
            if upto is not None:
                keep = g.idx < upto
                flat, ov = flat[:, keep], ov[:, keep]
            buf = buf.index_add(0, flat.reshape(-1), ov.reshape(-1))
        return self._interior(buf, 0) + self._interior(buf, 1)

    # ----- Poisson ------------------------------------------------------------------------------
    def solve(self, rho: torch.Tensor, potential: bool = False):
        """(field_x, field_y[, potential]) of a density map (area per bin / bin area).

        b = a / (wu^2 + wv^2); ex = S_x[wu C_y b], ey = S_y[wv C_x b]: four 1-D passes."""
        return self._solve(rho, self.k_psi, self.k_psi * self.wu, self.k_psi * self.wv, potential)

    def _solve(self, rho, k, kx, ky, potential: bool):
        if self.dense:
            a = self.cx @ rho @ self.cy.T
            ex = self.sx.T @ (a * kx) @ self.cy
            ey = self.cx.T @ (a * ky) @ self.sy
            if potential:
                return ex, ey, self.cx.T @ (a * k) @ self.cy
            return ex, ey
        fx, fy = self.fx, self.fy
        a = fx.dct(fy.dct(rho).T).T  # DCT along y, then along x
        if self.nbx == self.nby:  # both fields in one batch of each pass
            r = fy.cos_synth(torch.stack([a * kx, (a * ky).T]))
            s = fx.sin_synth(r.transpose(1, 2))
            ex, ey = s[0].T, s[1]
        else:
            ex = fx.sin_synth(fy.cos_synth(a * kx).T).T
            ey = fy.sin_synth(fx.cos_synth((a * ky).T).T)
        if potential:
            return ex, ey, fx.cos_synth(fy.cos_synth(a * k).T).T
        return ex, ey

    def _fields(self, buf: torch.Tensor, energy: bool):
        """From the scattered charges `buf` (both maps, padded): (energy or None, the non-filler map, and
        the fields x and y in padded buffers laid out like `buf`, for the gather)."""
        m_real = self._interior(buf, 0)
        q = m_real + self._interior(buf, 1) + self.fixed_t
        res = self._solve(q, self._k_q, self._kx_q, self._ky_q, energy)
        e = 0.5 * float((q * res[2]).sum()) if energy else None
        fxb = torch.zeros(2 * self.region, dtype=buf.dtype, device=self.device)
        fyb = torch.zeros(2 * self.region, dtype=buf.dtype, device=self.device)
        for r in (0, 1):
            self._interior(fxb, r).copy_(res[0])
            self._interior(fyb, r).copy_(res[1])
        return e, m_real, fxb, fyb

    def energy_grad_v(self, v: torch.Tensor, energy: bool = False):
        """(energy or None, dD/dc (2 x N), map of the non-filler nodes) at centres v (2 x N)."""
        if self.kernel == "numba":
            return self._energy_grad_numba(v, energy)
        buf = torch.zeros(2 * self.region, dtype=v.dtype, device=self.device)
        st = []
        for g in self._g:
            flat, ov = self._stencil(v, g)
            fl = flat.view(-1)
            buf.index_add_(0, fl, ov.view(-1))
            st.append((g, fl, ov))
        e, m_real, fxb, fyb = self._fields(buf, energy)
        grad = torch.empty_like(v)
        for g, fl, ov in st:
            gx = (ov * fxb.index_select(0, fl).view_as(ov)).sum(0)
            gy = (ov * fyb.index_select(0, fl).view_as(ov)).sum(0)
            grad.index_copy_(1, g.idx, torch.stack([gx, gy]).neg_())
        return e, grad, m_real

    def _energy_grad_numba(self, v: torch.Tensor, energy: bool):
        """`energy_grad_v` with the stencils' scatter and gather in numba (same maps, same solve)."""
        from flow.placer.kernels import density_gather, density_scatter

        vx, vy = v[0].contiguous().numpy(), v[1].contiguous().numpy()
        buf = np.zeros(2 * self.region, dtype=vx.dtype)
        org = self._origins
        density_scatter(vx, vy, *self._nodes, buf, *org)
        e, m_real, fxb, fyb = self._fields(torch.from_numpy(buf), energy)
        grad = torch.empty_like(v)
        gn = grad.numpy()
        nd = self._nodes
        density_gather(nd[4], nd[6], nd[7], nd[12], fxb.numpy(), fyb.numpy(), gn[0], gn[1], *org)
        return e, grad, m_real

    def energy_grad(self, cx: torch.Tensor, cy: torch.Tensor, energy: bool = False):
        """(energy or None, dD/dcx, dD/dcy, map of the non-filler nodes)."""
        e, g, m = self.energy_grad_v(torch.stack([cx, cy]), energy)
        return e, g[0], g[1], m

    def overflow(self, real_map: torch.Tensor, real_area: float) -> float:
        """Sum over bins of the movable area above the free capacity, over the movable area."""
        return float((real_map - self.capacity).clamp(min=0).sum()) / max(real_area, 1e-12)
