"""Torch tensors of a design for global placement: movable nodes first, fixed pins as constants."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from flow.design import Design, Placement
from flow.metrics.hpwl import oriented_offsets


@dataclass
class PlaceNetlist:
    """Nets of degree 2..ignore_degree that touch a movable node, in CSR order.

    Node slots ``0..n_mov-1`` are the movable nodes ``mov_idx``; slots ``n_mov..`` are fixed
    nodes at constant centres ``fixed_cx/cy``. ``pin_slot`` maps each kept pin to a slot.
    """

    mov_idx: np.ndarray
    mov_w: torch.Tensor
    mov_h: torch.Tensor
    fixed_cx: torch.Tensor
    fixed_cy: torch.Tensor
    pin_slot: torch.Tensor
    pin_ox: torch.Tensor
    pin_oy: torch.Tensor
    pin_net: torch.Tensor
    net_weight: torch.Tensor
    num_nets: int
    mov_pins: torch.Tensor  # kept pins per movable node (weighted), for the preconditioner

    @property
    def n_mov(self) -> int:
        return len(self.mov_idx)


def build_netlist(design: Design, placement: Placement, movable: np.ndarray, *, ignore_degree: int,
                  device: torch.device, dtype: torch.dtype) -> PlaceNetlist:
    """Tensors for the nodes in the bool mask `movable` (placed with orientation N)."""
    d = design
    orient = placement.orient.copy()
    orient[movable] = 0
    w, h = d.oriented_size(orient)
    mov_idx = np.flatnonzero(movable)
    fix_idx = np.flatnonzero(~movable)
    slot = np.empty(d.num_nodes, np.int64)
    slot[mov_idx] = np.arange(len(mov_idx))
    slot[fix_idx] = len(mov_idx) + np.arange(len(fix_idx))
    deg = d.net_degree
    pin_net = d.pin_net
    mov_pin = movable[d.pin_node]
    net_has_mov = np.bincount(pin_net, weights=mov_pin, minlength=d.num_nets) > 0
    keep_net = (deg >= 2) & (deg <= ignore_degree) & net_has_mov
    keep_pin = keep_net[pin_net]
    new_id = np.cumsum(keep_net) - 1
    ox, oy = oriented_offsets(d.pin_dx, d.pin_dy, orient[d.pin_node])
    pn = d.pin_node[keep_pin]
    wts = d.net_weight[keep_net]
    npins = np.bincount(slot[pn], weights=d.net_weight[pin_net[keep_pin]], minlength=d.num_nodes)[: len(mov_idx)]
    fx = placement.x[fix_idx] + 0.5 * w[fix_idx]
    fy = placement.y[fix_idx] + 0.5 * h[fix_idx]

    def t(a, dt=dtype):
        return torch.as_tensor(np.ascontiguousarray(a), dtype=dt, device=device)

    return PlaceNetlist(
        mov_idx=mov_idx, mov_w=t(w[mov_idx]), mov_h=t(h[mov_idx]), fixed_cx=t(fx), fixed_cy=t(fy),
        pin_slot=t(slot[pn], torch.int64), pin_ox=t(ox[keep_pin]), pin_oy=t(oy[keep_pin]),
        pin_net=t(new_id[pin_net[keep_pin]], torch.int64), net_weight=t(wts), num_nets=int(keep_net.sum()),
        mov_pins=t(npins),
    )
