"""Weighted-average wirelength (ePlace / DREAMPlace) with its analytic gradient.

WA_e = sum x e^{x/g} / sum e^{x/g} - sum x e^{-x/g} / sum e^{-x/g}, per net and direction,
shifted by the net max/min for stability. x and y are one flat problem (y nets offset by the
net count); everything is a scatter over pins (no loop per net).
"""

from __future__ import annotations

import torch

from flow.placer.netlist import PlaceNetlist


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


class FlatNets:
    """Index tensors of a netlist for the flat x|y problem; `kernel` "numba": the fused CPU kernel
    (flow.placer.kernels) computes the wirelength, on the same arrays."""

    def __init__(self, nl: PlaceNetlist, kernel: str = "torch"):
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
        self.kernel = check_kernel(kernel, nl.pin_slot.device)
        if not self.sorted:  # the fused kernel walks nets as contiguous pin ranges
            self.kernel = "torch"
        if self.kernel == "numba":
            self.np_slot, self.np_off = self.slot.numpy(), self.off.numpy()
            self.np_start = torch.cat([torch.zeros(1, dtype=torch.int64), self.lengths.cumsum(0)]).numpy()
            self.np_weight = self.weight.numpy()
            from flow.placer.kernels import scratch

            self.np_work = scratch(self.np_start, self.np_slot, 2 * self.n_slots)


# global placement's kernels: from ICCAD04 size on (ibm04, 27k cells: 20 % less per gradient evaluation)
AUTO_NUMBA_NODES = 10_000
# detailed placement's kernels make exactly the numpy path's moves, so "auto" takes them from this size on
# (below it numba's load costs more than it saves)
AUTO_NUMBA_DP_CELLS = 5_000


def check_kernel(kernel: str, device: torch.device | str, n_mov: int = 0, auto_from: int = AUTO_NUMBA_NODES) -> str:
    """The kernels to use for PlacerParams.kernels = `kernel` ("auto": numba on the CPU for problems of
    `auto_from` movable nodes or more when numba is installed, else torch), or a FlowError saying why
    they cannot run here."""
    from flow.errors import FlowError

    cpu = getattr(device, "type", str(device)) == "cpu"
    if kernel == "auto":
        if n_mov < auto_from or not cpu:  # numba not even imported
            return "torch"
        from flow.placer import kernels

        return "numba" if kernels.available() else "torch"
    if kernel not in ("torch", "numba"):
        raise FlowError(f"placer kernels {kernel!r}: expected 'auto', 'torch' or 'numba'")
    if kernel == "numba":
        from flow.placer import kernels

        if not kernels.available():
            raise FlowError("placer kernels 'numba' need numba (a dependency of the package: pip install numba)")
        if not cpu:
            raise FlowError(f"placer kernels 'numba' run on the CPU only (device {device})")
    return kernel


def wirelength_grad(fn: FlatNets, cx: torch.Tensor, cy: torch.Tensor,
                    gamma: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, float]:
    """(WA value, dWL/dcx, dWL/dcy, HPWL of the kept nets) over the movable slots."""
    allc = torch.cat([cx[: fn.n_mov], fn.fixed_cx, cy[: fn.n_mov], fn.fixed_cy])
    if fn.kernel == "numba":
        from flow.placer.kernels import wa_grad

        val, grad, hp = wa_grad(allc.numpy(), fn.np_slot, fn.np_off, fn.np_start, fn.np_weight, gamma, fn.np_work)
        g = torch.from_numpy(grad)
        return torch.tensor(val, dtype=allc.dtype), g[: fn.n_mov], g[fn.n_slots : fn.n_slots + fn.n_mov], hp
    p = _g(allc, fn.slot) + fn.off
    val, gp, hp = wa_flat(p, fn.seg, fn.n, gamma, None if fn.unit else fn.weight,
                          fn.lengths if fn.sorted else None)
    g = torch.zeros(2 * fn.n_slots, dtype=p.dtype, device=p.device).index_add_(0, fn.slot, gp)
    return val, g[: fn.n_mov], g[fn.n_slots : fn.n_slots + fn.n_mov], float(hp)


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
