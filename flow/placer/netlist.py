"""Torch tensors of a design for global placement: movable nodes first, fixed pins as constants."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from flow.design import Design, Placement
from flow.errors import FlowError
from flow.metrics.hpwl import oriented_offsets


@dataclass
class PlaceNetlist:
    """Nets of degree 2..ignore_degree that touch a movable node, in CSR order.

    Node slots ``0..n_mov-1`` are the movable nodes ``mov_idx``; slots ``n_mov..`` are fixed
    nodes at constant centres ``fixed_cx/cy``. ``pin_slot`` maps each kept pin to a slot. In the
    "design" order ``mov_idx`` is sorted; in the "netlist" order (:func:`locality_order`) it is the
    sorted nodes permuted, ``mov_idx == np.sort(mov_idx)[rank_slot.argsort()]``: ``rank_slot[r]`` is the
    slot of the r-th movable node in design order.
    """

    mov_idx: np.ndarray
    rank_slot: np.ndarray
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

    @property
    def mov_sorted(self) -> np.ndarray:
        """The movable nodes in design order (``rank_slot`` gives their slots)."""
        return self.mov_idx[self.rank_slot]


ORDERS = ("design", "netlist")
AUTO_NETLIST_ORDER = 500_000  # movable nodes from which `node_order` "auto" numbers by the netlist


def resolve_order(order: str, n_mov: int) -> str:
    """`PlacerParams.node_order` for a problem of `n_mov` movable nodes: "design" or "netlist"."""
    if order == "auto":
        return "netlist" if n_mov >= AUTO_NETLIST_ORDER else "design"
    return order


def locality_order(node: np.ndarray, net: np.ndarray, n_nodes: int, n_nets: int) -> np.ndarray:
    """A permutation of nodes ``0..n_nodes-1`` that gives nodes sharing nets nearby numbers: reverse
    Cuthill-McKee on the node-net incidence graph of pins (``node[i]`` on ``net[i]``), nets dropped.
    A net's pins then read a few cache lines of the position arrays, where a netlist numbered at random
    (a generated design's) reads one line per pin: the placer's kernels at a million cells wait on memory."""
    import scipy.sparse as sp  # here: scipy's import is start-up time that the design order does not need
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    n = n_nodes + n_nets
    a = sp.csr_matrix((np.ones(len(node), np.int32), (node, n_nodes + net)), shape=(n, n))
    perm = reverse_cuthill_mckee((a + a.T).tocsr(), symmetric_mode=True)
    return perm[perm < n_nodes].astype(np.int64)


def _net_ranges(start: np.ndarray, nets: np.ndarray) -> np.ndarray:
    """The pins of `nets` (CSR `start`), net after net in the order given."""
    lens = start[nets + 1] - start[nets]
    ends = np.cumsum(lens)
    return np.repeat(start[nets] - (ends - lens), lens) + np.arange(int(ends[-1]) if len(ends) else 0)


def build_netlist(design: Design, placement: Placement, movable: np.ndarray, *, ignore_degree: int,
                  device: torch.device, dtype: torch.dtype, order: str = "design") -> PlaceNetlist:
    """Tensors for the nodes in the bool mask `movable` (placed with orientation N); `order` numbers the
    movable slots and the nets: "design" as the design does, "netlist" by :func:`locality_order`, nets by
    their first movable slot (the same problem, its floating-point sums in another order)."""
    if order not in ORDERS:
        raise FlowError(f"placer node_order {order!r}: expected one of {ORDERS}")
    d = design
    orient = placement.orient.copy()
    orient[movable] = 0
    w, h = d.oriented_size(orient)
    mov_sorted = np.flatnonzero(movable)
    fix_idx = np.flatnonzero(~movable)
    n_mov = len(mov_sorted)
    pin_net = d.pin_net
    mov_pin = movable[d.pin_node]
    net_has_mov = np.bincount(pin_net, weights=mov_pin, minlength=d.num_nets) > 0
    keep_net = (d.net_degree >= 2) & (d.net_degree <= ignore_degree) & net_has_mov
    nets = np.flatnonzero(keep_net)  # the kept nets in their new order
    rank_slot = np.arange(n_mov)
    if order == "netlist" and n_mov:
        on = keep_net[pin_net] & mov_pin
        net_id = np.cumsum(keep_net) - 1
        perm = locality_order((np.cumsum(movable) - 1)[d.pin_node[on]], net_id[pin_net[on]], n_mov, len(nets))
        rank_slot[perm] = np.arange(n_mov)
    slot = np.empty(d.num_nodes, np.int64)
    slot[mov_sorted] = rank_slot
    slot[fix_idx] = n_mov + np.arange(len(fix_idx))
    if order == "netlist" and n_mov:  # each kept net's least movable slot, over its own pins only
        kept = _net_ranges(d.net_start, nets)
        lens = d.net_start[nets + 1] - d.net_start[nets]
        first = np.minimum.reduceat(np.where(mov_pin[kept], slot[d.pin_node[kept]], n_mov), np.cumsum(lens) - lens)
        nets = nets[np.argsort(first, kind="stable")]
    new_id = np.full(d.num_nets, -1, np.int64)
    new_id[nets] = np.arange(len(nets))
    pins = _net_ranges(d.net_start, nets)  # grouped by net in the new order, in design order within
    mov_idx = mov_sorted[np.argsort(rank_slot)]
    ox, oy = oriented_offsets(d.pin_dx, d.pin_dy, orient[d.pin_node])
    pn = d.pin_node[pins]
    npins = np.bincount(slot[pn], weights=d.net_weight[pin_net[pins]], minlength=d.num_nodes)[:n_mov]
    fx = placement.x[fix_idx] + 0.5 * w[fix_idx]
    fy = placement.y[fix_idx] + 0.5 * h[fix_idx]

    def t(a, dt=dtype):
        return torch.as_tensor(np.ascontiguousarray(a), dtype=dt, device=device)

    return PlaceNetlist(
        mov_idx=mov_idx, rank_slot=rank_slot, mov_w=t(w[mov_idx]), mov_h=t(h[mov_idx]), fixed_cx=t(fx),
        fixed_cy=t(fy), pin_slot=t(slot[pn], torch.int64), pin_ox=t(ox[pins]), pin_oy=t(oy[pins]),
        pin_net=t(new_id[pin_net[pins]], torch.int64), net_weight=t(d.net_weight[nets]), num_nets=len(nets),
        mov_pins=t(npins),
    )
