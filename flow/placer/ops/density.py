"""The electrostatic density operator (ePlace): charges on a bin grid, Poisson solved spectrally.

Movable nodes narrower than sqrt(2) bins are stretched to sqrt(2) bins with their area preserved.
Fixed objects inside the core are pre-accumulated (exact overlap) as obstacles. The field is the
negative gradient of the potential; the density gradient of a node is minus its charge-weighted
field, gathered with the same overlap stencil that scattered its charge.

The charges are scattered into a grid padded by one bin on each side (the part of a stretched node
outside the core lands in the padding and is dropped), so the stencil needs no bounds masks; the
Poisson solve's DCT / DST passes are scipy.fft's on the CPU and length-N torch real FFTs (Makhoul's
reordering) elsewhere (`flow.placer.ops.dct`), for both backends. The scatter and the gather have two backends
(`flow.placer.ops.backend` picks one):

- "torch": one vectorised stencil per group of nodes spanning the same bins; the only GPU path, and the
  reference the numba kernels are tested against (tests/placer/test_kernels.py).
- "numba": node by node over each node's stencil (ICCAD04 ibm04: 5.7 against 6.3 ms per evaluation);
  its sums run in another order, so it agrees with torch to float32 rounding, not bit for bit; at every
  thread count it is the same bit for bit (see `_density_scatter`).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from flow.placer.ops.dct import Spectral1D, poisson_cpu, row_blocks
from flow.placer.ops.jit import CHUNKS, kernel, prange, thread_count

SQRT2 = math.sqrt(2.0)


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
                 device: torch.device, dtype: torch.dtype, backend: str = "torch"):
        self.backend = backend  # "numba": the stencils' scatter and gather by this module's kernels (CPU)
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
        self.cpu = torch.device(device).type == "cpu"  # the solve by scipy.fft (`poisson_cpu`)
        self._w16 = None  # its weights (`_sixteenths`)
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
        if self.backend == "numba":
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

    def _sixteenths(self, *tables: torch.Tensor) -> tuple[np.ndarray, ...]:
        """`poisson_cpu`'s weights (the tables over 16, exactly), made once for the tables last given."""
        if self._w16 is None or any(a is not b for a, b in zip(self._w16[0], tables, strict=True)):
            self._w16 = (tables, tuple((t / 16.0).numpy() for t in tables))
        return self._w16[1]

    def _solve(self, rho, k, kx, ky, potential: bool):
        if self.dense:
            a = self.cx @ rho @ self.cy.T
            ex = self.sx.T @ (a * kx) @ self.cy
            ey = self.cx.T @ (a * ky) @ self.sy
            if potential:
                return ex, ey, self.cx.T @ (a * k) @ self.cy
            return ex, ey
        if self.cpu:
            out = poisson_cpu(rho.numpy(), *self._sixteenths(k, kx, ky), potential, thread_count())
            return tuple(torch.from_numpy(r) for r in out)
        fx, fy = self.fx, self.fy
        n = thread_count()  # every pass on fixed blocks of rows (flow.placer.ops.dct.row_blocks)

        def run(f, x):
            return row_blocks(f, x, n)

        a = run(fx.dct, run(fy.dct, rho).T).T  # DCT along y, then along x
        if self.nbx == self.nby:  # both fields in one batch of each pass
            r = run(fy.cos_synth, torch.stack([a * kx, (a * ky).T]))
            s = run(fx.sin_synth, r.transpose(1, 2))
            ex, ey = s[0].T, s[1]
        else:
            ex = run(fx.sin_synth, run(fy.cos_synth, a * kx).T).T
            ey = run(fy.sin_synth, run(fx.cos_synth, (a * ky).T).T)
        if potential:
            return ex, ey, run(fx.cos_synth, run(fy.cos_synth, a * k).T).T
        return ex, ey

    def _fields(self, buf: torch.Tensor, energy: bool):
        """From the scattered charges `buf` (both maps, padded): (energy or None, the non-filler map, and
        the fields x and y in padded buffers laid out like `buf`, for the gather)."""
        m_real = self._interior(buf, 0)
        if self.backend == "numba" and not energy:
            return None, m_real, *self._fields_numba(buf)
        q = m_real + self._interior(buf, 1) + self.fixed_t
        res = self._solve(q, self._k_q, self._kx_q, self._ky_q, energy)
        e = 0.5 * float((q * res[2]).sum()) if energy else None
        fxb = torch.zeros(2 * self.region, dtype=buf.dtype, device=self.device)
        fyb = torch.zeros(2 * self.region, dtype=buf.dtype, device=self.device)
        for r in (0, 1):
            self._interior(fxb, r).copy_(res[0])
            self._interior(fyb, r).copy_(res[1])
        return e, m_real, fxb, fyb

    def _fields_numba(self, buf: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`_fields`' padded field buffers by the threaded kernels around the solve (the same bits)."""
        b = buf.numpy()
        q = np.empty((self.nbx, self.nby), dtype=b.dtype)
        charge_sum(b, self.fixed_t.numpy(), self.region, self.pny, q)
        ex, ey = (r.numpy() for r in self._solve(torch.from_numpy(q), self._k_q, self._kx_q, self._ky_q, False))
        fxb, fyb = np.zeros(2 * self.region, dtype=b.dtype), np.zeros(2 * self.region, dtype=b.dtype)
        field_pad(ex, ey, self.region, self.pny, fxb, fyb)
        return torch.from_numpy(fxb), torch.from_numpy(fyb)

    def energy_grad_v(self, v: torch.Tensor, energy: bool = False):
        """(energy or None, dD/dc (2 x N), map of the non-filler nodes) at centres v (2 x N)."""
        if self.backend == "numba":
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
        vx, vy = v[0].contiguous().numpy(), v[1].contiguous().numpy()
        buf = np.zeros(2 * self.region, dtype=vx.dtype)
        if thread_count() == 1:
            return self._energy_grad_serial(vx, vy, buf, v, energy)
        org = self._origins
        density_scatter(vx, vy, *self._nodes, buf, *org)
        e, m_real, fxb, fyb = self._fields(torch.from_numpy(buf), energy)
        grad = torch.empty_like(v)
        gn = grad.numpy()
        nd = self._nodes
        density_gather(nd[4], nd[6], nd[7], nd[12], fxb.numpy(), fyb.numpy(), gn[0], gn[1], *org)
        return e, grad, m_real

    def _energy_grad_serial(self, vx, vy, buf, v: torch.Tensor, energy: bool):
        """`_energy_grad_numba` by the one-thread kernels (the same bits)."""
        density_scatter_serial(vx, vy, *self._nodes, buf)
        e, m_real, fxb, fyb = self._fields(torch.from_numpy(buf), energy)
        grad = torch.empty_like(v)
        gn = grad.numpy()
        density_gather_serial(vx, vy, *self._nodes, fxb.numpy(), fyb.numpy(), gn[0], gn[1])
        return e, grad, m_real

    def energy_grad(self, cx: torch.Tensor, cy: torch.Tensor, energy: bool = False):
        """(energy or None, dD/dcx, dD/dcy, map of the non-filler nodes)."""
        e, g, m = self.energy_grad_v(torch.stack([cx, cy]), energy)
        return e, g[0], g[1], m

    def overflow(self, real_map: torch.Tensor, real_area: float) -> float:
        """Sum over bins of the movable area above the free capacity, over the movable area."""
        return float((real_map - self.capacity).clamp(min=0).sum()) / max(real_area, 1e-12)


# ----- numba


def _stencil_origin(j, vx, vy, c0x, c0y, sbx, sby, reg, ibx, iby, nbx, nby, pny):
    """Node j's stencil: the fractions (fx, fy) of its stretched box's lower-left within its first bin,
    its far ends (ex, ey) in bins from that bin, and the flat index of that bin in the padded grid."""
    tx = vx[j] * ibx - c0x[j]
    ty = vy[j] * iby - c0y[j]
    ix = min(max(math.floor(tx), -1.0), nbx)
    iy = min(max(math.floor(ty), -1.0), nby)
    fx, fy = tx - ix, ty - iy
    return fx, fy, fx + sbx[j], fy + sby[j], reg[j] + (int(ix) + 1) * pny + int(iy) + 1


stencil_origin = kernel(_stencil_origin, inline=True)


BUCKET = 1024  # flat bins per bucket of the scatter's load balance


def _density_origins(vx, vy, c0x, c0y, sbx, sby, reg, kx, ky, ibx, iby, nbx, nby, pny, ofx, ofy, oex, oey,
                     obase, load):
    """Every node's `stencil_origin` into ofx..obase, on the threads; load[c, q]: the stencil bins of
    chunk c's nodes whose first bin lies in bucket q (the scatter splits the grid by it)."""
    n = len(vx)
    for c in prange(CHUNKS):
        load[c, :] = 0
        for j in range(c * n // CHUNKS, (c + 1) * n // CHUNKS):
            fx, fy, ex, ey, base = stencil_origin(j, vx, vy, c0x, c0y, sbx, sby, reg, ibx, iby, nbx, nby, pny)
            ofx[j] = fx
            ofy[j] = fy
            oex[j] = ex
            oey[j] = ey
            obase[j] = base
            load[c, base // BUCKET] += kx[j] * ky[j]


def _grid_parts(load, parts):
    """Flat-bin bounds of `parts` consecutive ranges of about equal load (bucket-aligned)."""
    per = load.sum(axis=0)
    total = per.sum()
    bounds = np.empty(parts + 1, np.int64)
    bounds[0] = 0
    acc = 0
    p = 1
    for q in range(len(per)):
        acc += per[q]
        while p < parts and acc * parts >= p * total:
            bounds[p] = (q + 1) * BUCKET
            p += 1
    for r in range(p, parts + 1):
        bounds[r] = len(per) * BUCKET
    return bounds


def _scatter_node(fx, fy, ex, ey, base, saj, kxj, kyj, pny, buf, lo, hi):
    """One node's stretched-box overlap with the bins of its kx x ky stencil (origin fx..base, see
    `stencil_origin`) added into the bins lo:hi of `buf`."""
    for a in range(max(0, (lo - base - kyj) // pny + 1), min(kxj, (hi - base + pny - 1) // pny)):
        ox = min(a + 1.0, ex) - max(a * 1.0, fx)
        if ox <= 0:
            continue
        ox *= saj
        col = base + a * pny
        for b in range(max(0, lo - col), min(kyj, hi - col)):
            oy = min(b + 1.0, ey) - max(b * 1.0, fy)
            if oy > 0:
                buf[col + b] += ox * oy


def _gather_node(fx, fy, ex, ey, base, saj, kxj, kyj, pny, fxb, fyb):
    """The overlap-weighted field (x, y) over one node's stencil."""
    sx = 0.0
    sy = 0.0
    for a in range(kxj):
        ox = min(a + 1.0, ex) - max(a * 1.0, fx)
        if ox <= 0:
            continue
        ox *= saj
        for b in range(kyj):
            oy = min(b + 1.0, ey) - max(b * 1.0, fy)
            if oy > 0:
                k = base + a * pny + b
                sx += ox * oy * fxb[k]
                sy += ox * oy * fyb[k]
    return sx, sy


_scatter_node = kernel(_scatter_node, inline=True)
_gather_node = kernel(_gather_node, inline=True)


def _density_scatter(vx, vy, c0x, c0y, sbx, sby, sa, reg, kx, ky, ibx, iby, nbx, nby, pny, buf, ofx, ofy, oex,
                     oey, obase, parts):
    """Add each node's stretched-box overlap with the bins of its kx x ky stencil into `buf` (the padded
    flat grids of `ElectroDensity`; `reg`: its map's offset). Each thread owns a range
    of the bins and adds into it node by node in node order, so every bin gets the one-thread pass's sum,
    bit for bit, at every thread count; ofx..obase: scratch for the nodes' stencil origins; `parts`: the
    threads."""
    load = np.empty((CHUNKS, (len(buf) + BUCKET - 1) // BUCKET + 1), np.int64)
    _density_origins_c(vx, vy, c0x, c0y, sbx, sby, reg, kx, ky, ibx, iby, nbx, nby, pny, ofx, ofy, oex, oey,
                       obase, load)
    bounds = _grid_parts(load, parts)
    for p in prange(parts):
        lo, hi = bounds[p], bounds[p + 1]
        for j in range(len(vx)):
            base = obase[j]
            if base >= hi or base + (kx[j] - 1) * pny + ky[j] <= lo:
                continue
            _scatter_node(ofx[j], ofy[j], oex[j], oey[j], base, sa[j], kx[j], ky[j], pny, buf, lo, hi)


def _density_gather(sa, kx, ky, pny, fxb, fyb, gx, gy, ofx, ofy, oex, oey, obase):
    """Minus the overlap-weighted field over each node's stencil (the density gradient), node by node on
    the threads, at the stencil origins the scatter left in ofx..obase."""
    for j in prange(len(gx)):
        sx, sy = _gather_node(ofx[j], ofy[j], oex[j], oey[j], obase[j], sa[j], kx[j], ky[j], pny, fxb, fyb)
        gx[j] = -sx
        gy[j] = -sy


def _charge_sum(buf, fixed, region, pny, q):
    """q = (movable map + filler map) + fixed map over the interior bins of the padded `buf` (torch's
    order of the two sums), row by row on the threads."""
    nbx, nby = q.shape
    for i in prange(nbx):
        r = (i + 1) * pny + 1
        for j in range(nby):
            q[i, j] = (buf[r + j] + buf[region + r + j]) + fixed[i, j]


charge_sum = kernel(_charge_sum, parallel=True)


def _field_pad(ex, ey, region, pny, fxb, fyb):
    """The fields ex, ey into the interiors of both regions of the padded (zeroed) fxb, fyb, row by row."""
    nbx, nby = ex.shape
    for i in prange(nbx):
        r = (i + 1) * pny + 1
        for j in range(nby):
            fxb[r + j] = ex[i, j]
            fxb[region + r + j] = ex[i, j]
            fyb[r + j] = ey[i, j]
            fyb[region + r + j] = ey[i, j]


field_pad = kernel(_field_pad, parallel=True)


def origin_scratch(n: int) -> tuple[np.ndarray, ...]:
    """The scatter's per-node stencil origins (fx, fy, ex, ey, flat base), read again by the gather."""
    return tuple(np.empty(n) for _ in range(4)) + (np.empty(n, np.int64),)


_density_origins_c = kernel(_density_origins, parallel=True)
_grid_parts = kernel(_grid_parts)
_density_scatter_c = kernel(_density_scatter, parallel=True)


def density_scatter(*args) -> None:
    """`_density_scatter` on numba's threads (its bins split into as many ranges)."""
    _density_scatter_c(*args, thread_count())


density_gather = kernel(_density_gather, parallel=True)


def _density_scatter_serial(vx, vy, c0x, c0y, sbx, sby, sa, reg, kx, ky, ibx, iby, nbx, nby, pny, buf):
    """`_density_scatter` on one thread, node by node (the same bits, without the origins pass and the
    load balance: at 1 thread those cost 1.4x this, 27 against 19 ms on the adaptec1-like design)."""
    for j in range(len(vx)):
        fx, fy, ex, ey, base = stencil_origin(j, vx, vy, c0x, c0y, sbx, sby, reg, ibx, iby, nbx, nby, pny)
        _scatter_node(fx, fy, ex, ey, base, sa[j], kx[j], ky[j], pny, buf, 0, len(buf))


def _density_gather_serial(vx, vy, c0x, c0y, sbx, sby, sa, reg, kx, ky, ibx, iby, nbx, nby, pny, fxb, fyb, gx, gy):
    """`_density_gather` on one thread, its stencil origins computed again (the serial scatter keeps none)."""
    for j in range(len(vx)):
        fx, fy, ex, ey, base = stencil_origin(j, vx, vy, c0x, c0y, sbx, sby, reg, ibx, iby, nbx, nby, pny)
        sx, sy = _gather_node(fx, fy, ex, ey, base, sa[j], kx[j], ky[j], pny, fxb, fyb)
        gx[j] = -sx
        gy[j] = -sy


density_scatter_serial = kernel(_density_scatter_serial)
density_gather_serial = kernel(_density_gather_serial)

