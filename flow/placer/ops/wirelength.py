"""The weighted-average wirelength operator (ePlace / DREAMPlace) with its analytic gradient.

WA_e = sum x e^{x/g} / sum e^{x/g} - sum x e^{-x/g} / sum e^{-x/g}, per net and direction,
shifted by the net max/min for stability. x and y are one flat problem (y nets offset by the
net count). Two backends (`flow.placer.ops.backend` picks one):

- "torch": a scatter over pins (no loop per net), ten gathers and scatters over all pins; the only GPU
  path, and the reference the numba kernel is tested against (tests/placer/test_kernels.py).
- "numba": one fused pass per net, like DREAMPlace's C++ operator (memory-bound torch took about a third
  of the placer's time at 210k cells; ICCAD04 ibm04: 4.4 against 5.9 ms per evaluation). Same formula,
  same float32 inputs; its sums run in float64 and in another order, so it agrees with torch to float32
  rounding, not bit for bit; at every thread count it is the same bit for bit (see `_wa_flat_grad`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from flow.errors import FlowError
from flow.placer.netlist import PlaceNetlist
from flow.placer.ops.jit import CHUNKS, kernel, prange, thread_count


def _seg_max(v: torch.Tensor, seg: torch.Tensor, n: int, lengths: torch.Tensor | None = None) -> torch.Tensor:
    if lengths is not None:  # sorted segments: segment_reduce is faster on the CPU
        return torch.segment_reduce(v, "max", lengths=lengths)
    out = torch.full((n,), -torch.inf, dtype=v.dtype, device=v.device)
    return out.scatter_reduce_(0, seg, v, "amax", include_self=True)


def _seg_min(v: torch.Tensor, seg: torch.Tensor, n: int, lengths: torch.Tensor | None = None) -> torch.Tensor:
    if lengths is not None:
        return torch.segment_reduce(v, "min", lengths=lengths)
    out = torch.full((n,), torch.inf, dtype=v.dtype, device=v.device)
    return out.scatter_reduce_(0, seg, v, "amin", include_self=True)


def _g(v: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    return torch.index_select(v, 0, idx)


def _seg_sum(v: torch.Tensor, seg: torch.Tensor, n: int) -> torch.Tensor:
    return torch.zeros(n, dtype=v.dtype, device=v.device).index_add_(0, seg, v)


def wa_flat(p: torch.Tensor, seg: torch.Tensor, n: int, gamma: float, weight: torch.Tensor | None = None,
            lengths: torch.Tensor | None = None):
    """WA wirelength of flat pin coordinates `p` grouped by `seg` (n groups; `lengths` per group
    when `seg` is sorted). Returns (value, dWL/dp, exact HPWL of the same groups)."""
    inv = 1.0 / gamma
    pmax = _seg_max(p, seg, n, lengths)
    pmin = _seg_min(p, seg, n, lengths)
    ea = torch.exp((p - _g(pmax, seg)) * inv)
    eb = torch.exp((_g(pmin, seg) - p) * inv)
    sa = _seg_sum(ea, seg, n)
    sb = _seg_sum(eb, seg, n)
    wa_p = _seg_sum(p * ea, seg, n) / sa
    wa_m = _seg_sum(p * eb, seg, n) / sb
    val = wa_p - wa_m
    span = pmax - pmin
    gp = ea * _g(1.0 / sa, seg) * (1.0 + (p - _g(wa_p, seg)) * inv) - eb * _g(1.0 / sb, seg) * (
        1.0 - (p - _g(wa_m, seg)) * inv)
    if weight is not None:
        val = val * weight
        gp = gp * _g(weight, seg)
        span = span * weight
    return val.sum(), gp, span.sum()


def wa_wirelength_pins(p: torch.Tensor, seg: torch.Tensor, n: int, gamma: float,
                       weight: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """WA wirelength of pin coordinates `p` (P x 2) grouped by net `seg`; returns (value, dWL/dp)."""
    flat = torch.cat([p[:, 0], p[:, 1]])
    seg2 = torch.cat([seg, seg + n])
    w2 = None if weight is None else torch.cat([weight, weight])
    val, g, _ = wa_flat(flat, seg2, 2 * n, gamma, w2)
    return val, torch.stack([g[: len(seg)], g[len(seg) :]], 1)


# ----- numba


def _wa_net_sums(allc, slot, off, a, m, inv, pv, pa, pb):
    """One net's WA sums (pins a:a+m): its pin positions into pv and the two exponentials into pa / pb;
    returns (max, min, WA+ centre, WA- centre, sum of pa, sum of pb)."""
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
    # exp((mn - v) / gamma) = exp((mn - mx) / gamma) / exp((v - mx) / gamma): one exponential per
    # pin, where the quotient cannot overflow (every exp((v - mx) / gamma) above e^-500)
    wide = (mx - mn) * inv > 500.0
    e_span = math.exp((mn - mx) * inv)
    for t in range(m):
        v = pv[t]
        ea = math.exp((v - mx) * inv)
        eb = math.exp((mn - v) * inv) if wide else e_span / ea
        pa[t] = ea
        pb[t] = eb
        sa += ea
        sb += eb
        xa += v * ea
        xb += v * eb
    return mx, mn, xa / sa, xb / sb, sa, sb


_wa_net_sums_c = kernel(_wa_net_sums, inline=True)


def _wa_pin_grad(t, inv, pv, pa, pb, wp, wm, ca, cb):
    """dWA/dc of pin t of the net whose sums `_wa_net_sums` left in pv, pa, pb."""
    v = pv[t]
    return pa[t] * ca * (1.0 + (v - wp) * inv) - pb[t] * cb * (1.0 - (v - wm) * inv)


_wa_pin_grad_c = kernel(_wa_pin_grad, inline=True)


def _wa_net(allc, slot, off, a, b, wk, inv, pv, pa, pb, pg):
    """One net of `_wa_flat_grad` (pins a:b): writes each pin's dWA/dc into pg[a:b]; returns (weighted WA,
    weighted HPWL). pv, pa, pb: scratch of at least the net's size."""
    mx, mn, wp, wm, sa, sb = _wa_net_sums_c(allc, slot, off, a, b - a, inv, pv, pa, pb)
    ca = wk / sa
    cb = wk / sb
    for t in range(b - a):
        pg[a + t] = _wa_pin_grad_c(t, inv, pv, pa, pb, wp, wm, ca, cb)
    return wk * (wp - wm), wk * (mx - mn)


_wa_net_c = kernel(_wa_net, inline=True)


def _wa_net_add(allc, slot, off, a, b, wk, inv, pv, pa, pb, grad):
    """One net (pins a:b) of the one-pass kernels: adds each pin's dWA/dc into grad[slot]; returns (weighted
    WA, weighted HPWL). pv, pa, pb: scratch of at least the net's size."""
    mx, mn, wp, wm, sa, sb = _wa_net_sums_c(allc, slot, off, a, b - a, inv, pv, pa, pb)
    ca = wk / sa
    cb = wk / sb
    for t in range(b - a):
        grad[slot[a + t]] += _wa_pin_grad_c(t, inv, pv, pa, pb, wp, wm, ca, cb)
    return wk * (wp - wm), wk * (mx - mn)


_wa_net_add_c = kernel(_wa_net_add, inline=True)


def _sum_in_net_order(net_val, net_span):
    """(sum of net_val, sum of net_span) in net order: the one-pass kernel's sums, bit for bit."""
    val = 0.0
    span = 0.0
    for k in range(len(net_val)):
        val += net_val[k]
        span += net_span[k]
    return val, span


_sum_in_net_order_c = kernel(_sum_in_net_order, inline=True)


def _wa_flat_grad(allc, slot, off, start, weight, inv, grad, slot_ptr, slot_pins, pg, net_val, net_span):
    """WA of the flat x|y problem: for net k, pins start[k]:start[k+1] at allc[slot] + off; writes dWA/dc
    into `grad` (per slot) and returns (sum of weighted WA, sum of weighted HPWL). The nets run in CHUNKS
    chunks on the threads (each pin's gradient into pg, each net's terms into net_val / net_span); each
    slot then sums its pins' gradients in pin order (slot_ptr / slot_pins: the pins of each slot,
    ascending) and the nets' terms are summed in net order: the one-thread pass's sums, bit for bit."""
    n_net = len(start) - 1
    for c in prange(CHUNKS):
        k0 = c * n_net // CHUNKS
        k1 = (c + 1) * n_net // CHUNKS
        size = 1
        for k in range(k0, k1):
            size = max(size, start[k + 1] - start[k])
        pv = np.empty(size)
        pa = np.empty(size)
        pb = np.empty(size)
        for k in range(k0, k1):
            net_val[k] = 0.0
            net_span[k] = 0.0
            if start[k + 1] > start[k]:
                v, h = _wa_net_c(allc, slot, off, start[k], start[k + 1], weight[k], inv, pv, pa, pb, pg)
                net_val[k] = v
                net_span[k] = h
    for s in prange(len(grad)):
        grad[s] = 0.0
        for q in range(slot_ptr[s], slot_ptr[s + 1]):
            grad[s] += pg[slot_pins[q]]
    return _sum_in_net_order_c(net_val, net_span)


wa_flat_grad = kernel(_wa_flat_grad, parallel=True)


def _wa_flat_grad_serial(allc, slot, off, start, weight, inv, grad, pv, pa, pb):
    """`_wa_flat_grad` on one thread in one pass: each net's gradient added into `grad` (zeros on entry)
    as it is computed, the sums in the same order, so the same bits, without the per-pin buffer and the
    slots' second pass (at 1 thread that kernel costs 1.4x this one: the adaptec1-like design, 61 against
    44 ms). pv, pa, pb: scratch of the largest net's size."""
    val = 0.0
    span = 0.0
    for k in range(len(start) - 1):
        if start[k + 1] > start[k]:
            v, h = _wa_net_add_c(allc, slot, off, start[k], start[k + 1], weight[k], inv, pv, pa, pb, grad)
            val += v
            span += h
    return val, span


wa_flat_grad_serial = kernel(_wa_flat_grad_serial)


def _wa_flat_grad_halves(allc, slot, off, start, weight, inv, grad, net_val, net_span, pv, pa, pb):
    """`_wa_flat_grad_serial` on two threads: the x nets (the first half) on one, the y nets on the other.
    Their pins lie in disjoint slot ranges (x slots, then y slots), so each thread adds into its own half of
    `grad` (zeros on entry) in the one-thread order, with no per-pin buffer and no second pass; the nets'
    terms are summed in net order after. The same bits as the one-thread pass. pv, pa, pb: (2, largest
    net) scratch, a row per thread."""
    n_net = len(start) - 1
    half = n_net // 2
    for h in prange(2):
        for k in range(half * h, half + (n_net - half) * h):
            net_val[k] = 0.0
            net_span[k] = 0.0
            if start[k + 1] > start[k]:
                net_val[k], net_span[k] = _wa_net_add_c(allc, slot, off, start[k], start[k + 1], weight[k], inv,
                                                        pv[h], pa[h], pb[h], grad)
    return _sum_in_net_order_c(net_val, net_span)


wa_flat_grad_halves = kernel(_wa_flat_grad_halves, parallel=True)


def separable_halves(start: np.ndarray, slot: np.ndarray, n_slots: int) -> bool:
    """Whether the first half of the nets has its pins in the first half of the slots and the second half
    in the second (the flat x|y problem): then two threads run `_wa_flat_grad_halves`."""
    n_net = len(start) - 1
    if n_net < 2 or n_net % 2 or n_slots % 2 or len(slot) == 0:
        return False
    cut = int(start[n_net // 2])
    lo, hi = slot[:cut], slot[cut:]
    return bool((len(lo) == 0 or lo.max() < n_slots // 2) and (len(hi) == 0 or hi.min() >= n_slots // 2))


@dataclass(frozen=True)
class WAScratch:
    """The wirelength kernels' fixed arrays for one flat x|y problem (:func:`scratch`)."""

    slot_ptr: np.ndarray  # each slot's pins in pin order (CSR): the chunked kernel
    slot_pins: np.ndarray
    pin_grad: np.ndarray  # per pin: the chunked kernel's gradient buffer
    net_val: np.ndarray  # per net: the threaded kernels' WA and HPWL terms
    net_span: np.ndarray
    rows: tuple[np.ndarray, np.ndarray, np.ndarray]  # three of the largest net's size: the one-thread kernel
    halves: bool  # the two halves are separable (:func:`separable_halves`): the two-thread kernel runs
    rows2: tuple[np.ndarray, np.ndarray, np.ndarray]  # three (2, largest net): the two-thread kernel's


def scratch(start: np.ndarray, slot: np.ndarray, n_slots: int) -> WAScratch:
    """The kernels' fixed arrays for nets `start` (CSR) on `slot` of `n_slots` slots."""
    order = np.argsort(slot, kind="stable").astype(np.int64)
    ptr = np.zeros(n_slots + 1, dtype=np.int64)
    np.cumsum(np.bincount(slot, minlength=n_slots), out=ptr[1:])
    n_net = len(start) - 1
    size = int(np.diff(start).max(initial=1))
    return WAScratch(ptr, order, np.empty(len(slot)), np.empty(n_net), np.empty(n_net),
                     tuple(np.empty(size) for _ in range(3)), separable_halves(start, slot, n_slots),
                     tuple(np.empty((2, size)) for _ in range(3)))


def wa_grad(allc: np.ndarray, slot: np.ndarray, off: np.ndarray, start: np.ndarray, weight: np.ndarray,
            gamma: float, work: WAScratch | None = None) -> tuple[float, np.ndarray, float]:
    """(weighted WA, gradient per slot, weighted HPWL) of the flat x|y problem (see `_wa_flat_grad`);
    `work`: :func:`scratch` of (start, slot, len(allc)), made here when not given."""
    w = scratch(start, slot, len(allc)) if work is None else work
    threads = thread_count()
    if threads == 1:
        grad = np.zeros_like(allc)
        val, span = wa_flat_grad_serial(allc, slot, off, start, weight, 1.0 / gamma, grad, *w.rows)
    elif threads == 2 and w.halves:  # two threads: the x and y halves beat the chunked kernel's second pass
        grad = np.zeros_like(allc)
        val, span = wa_flat_grad_halves(allc, slot, off, start, weight, 1.0 / gamma, grad, w.net_val, w.net_span,
                                        *w.rows2)
    else:
        grad = np.empty_like(allc)
        val, span = wa_flat_grad(allc, slot, off, start, weight, 1.0 / gamma, grad, w.slot_ptr, w.slot_pins,
                                 w.pin_grad, w.net_val, w.net_span)
    return float(val), grad, float(span)


# ----- the operator


BACKENDS = ("torch", "numba")


class FlatNets:
    """Index tensors of a netlist for the flat x|y problem, and the `backend` that computes its wirelength
    ("numba": the fused CPU kernel on the same arrays; a netlist whose pins are not in net order, which
    the kernel walks as contiguous ranges, stays on torch)."""

    def __init__(self, nl: PlaceNetlist, backend: str = "torch"):
        if backend not in BACKENDS:
            raise FlowError(f"placer kernels {backend!r}: expected one of {BACKENDS}")
        n_slots = nl.n_mov + len(nl.fixed_cx)
        self.n_slots = n_slots
        self.seg = torch.cat([nl.pin_net, nl.pin_net + nl.num_nets])
        self.slot = torch.cat([nl.pin_slot, nl.pin_slot + n_slots])
        self.off = torch.cat([nl.pin_ox, nl.pin_oy])
        self.weight = torch.cat([nl.net_weight, nl.net_weight])
        self.unit = bool((nl.net_weight == 1).all())
        self.n = 2 * nl.num_nets
        self.lengths = torch.bincount(self.seg, minlength=self.n)
        self.sorted = bool((self.seg[1:] >= self.seg[:-1]).all()) and bool((self.lengths > 0).all())
        self.n_mov = nl.n_mov
        self.fixed_cx, self.fixed_cy = nl.fixed_cx, nl.fixed_cy
        self.backend = backend if self.sorted else "torch"
        if self.backend == "numba":
            self.np_slot, self.np_off = self.slot.numpy(), self.off.numpy()
            self.np_start = torch.cat([torch.zeros(1, dtype=torch.int64), self.lengths.cumsum(0)]).numpy()
            self.np_weight = self.weight.numpy()
            self.np_work = scratch(self.np_start, self.np_slot, 2 * self.n_slots)


def wirelength_grad(fn: FlatNets, cx: torch.Tensor, cy: torch.Tensor,
                    gamma: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, float]:
    """(WA value, dWL/dcx, dWL/dcy, HPWL of the kept nets) over the movable slots, on `fn`'s backend."""
    allc = torch.cat([cx[: fn.n_mov], fn.fixed_cx, cy[: fn.n_mov], fn.fixed_cy])
    return _GRAD[fn.backend](fn, allc, gamma)


def _grad_numba(fn: FlatNets, allc: torch.Tensor, gamma: float):
    """`wirelength_grad` by the fused kernel."""
    val, grad, hp = wa_grad(allc.numpy(), fn.np_slot, fn.np_off, fn.np_start, fn.np_weight, gamma, fn.np_work)
    g = torch.from_numpy(grad)
    return torch.tensor(val, dtype=allc.dtype), g[: fn.n_mov], g[fn.n_slots : fn.n_slots + fn.n_mov], hp


def _grad_torch(fn: FlatNets, allc: torch.Tensor, gamma: float):
    """`wirelength_grad` by torch's gathers and scatters (any device)."""
    p = _g(allc, fn.slot) + fn.off
    val, gp, hp = wa_flat(p, fn.seg, fn.n, gamma, None if fn.unit else fn.weight,
                          fn.lengths if fn.sorted else None)
    g = torch.zeros(2 * fn.n_slots, dtype=p.dtype, device=p.device).index_add_(0, fn.slot, gp)
    return val, g[: fn.n_mov], g[fn.n_slots : fn.n_slots + fn.n_mov], float(hp)


_GRAD = {"numba": _grad_numba, "torch": _grad_torch}


class WAWirelength(torch.autograd.Function):
    """Autograd wrapper of :func:`wa_wirelength_pins` (the analytic gradient as backward)."""

    @staticmethod
    def forward(ctx, p, seg, n, gamma):  # noqa: D102
        val, gp = wa_wirelength_pins(p, seg, n, gamma)
        ctx.save_for_backward(gp)
        return val

    @staticmethod
    def backward(ctx, grad_out):  # noqa: D102
        (gp,) = ctx.saved_tensors
        return grad_out * gp, None, None, None
