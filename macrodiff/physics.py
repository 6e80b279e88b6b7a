"""Differentiable placement physics on a MacroDiff+ graph, in normalized units.

Pin position = cell CENTRE + centre-relative pin offset (the edge feature). The authors' code adds
the offset to the lower-left corner; this module does not.
"""

from __future__ import annotations

import torch
from torch_geometric.data import HeteroData
from torch_geometric.utils import softmax

from macrodiff.graph import C2N

DEFAULT_GAMMA = 0.02  # WA smoothing in normalized units (core width = 2)


def cell_positions(data: HeteroData, mov_pos: torch.Tensor) -> torch.Tensor:
    """Centres of all cells: ``cell.pos`` with the movable macros replaced by ``mov_pos`` [M, 2]."""
    c = data["cell"]
    pos = c.pos.to(mov_pos.dtype).clone()
    pos[c.movable] = mov_pos
    return pos


def pin_positions(data: HeteroData, pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(pin xy [E, 2], net index [E]) of every graph pin given all cell centres ``pos``."""
    src, dst = data[C2N].edge_index
    return pos[src] + data[C2N].edge_attr.to(pos.dtype), dst


def net_hpwl_exact(data: HeteroData, pos: torch.Tensor) -> torch.Tensor:
    """Exact HPWL of every graph net over its graph pins (0 for a net with one pin)."""
    pins, net = pin_positions(data, pos)
    n = data["net"].num_nodes
    idx = net.unsqueeze(1).expand(-1, 2)
    hi = torch.full((n, 2), -torch.inf, dtype=pos.dtype, device=pos.device).scatter_reduce(0, idx, pins, "amax")
    lo = torch.full((n, 2), torch.inf, dtype=pos.dtype, device=pos.device).scatter_reduce(0, idx, pins, "amin")
    span = (hi - lo).clamp_min(0.0)
    return torch.nan_to_num(span, posinf=0.0, neginf=0.0).sum(1)


def net_hpwl_wa(data: HeteroData, pos: torch.Tensor, gamma: float = DEFAULT_GAMMA) -> torch.Tensor:
    """Smooth weighted-average HPWL of every graph net (differentiable in ``pos``)."""
    pins, net = pin_positions(data, pos)
    n = data["net"].num_nodes
    out = pos.new_zeros(n)
    for d in range(2):
        u = pins[:, d]
        a = softmax(u / gamma, net, num_nodes=n)
        b = softmax(-u / gamma, net, num_nodes=n)
        out = out + pos.new_zeros(n).index_add(0, net, u * (a - b))
    return out


def overlap_area(data: HeteroData, pos: torch.Tensor) -> torch.Tensor:
    """Total pairwise overlap area among the macros (movable and fixed) of one graph.

    Per axis, the overlap of two boxes with centres p_i, p_j and sizes s_i, s_j is
    clamp(min((s_i + s_j) / 2 - |p_i - p_j|, s_i, s_j), 0).
    """
    c = data["cell"]
    m = c.is_macro
    p, s = pos[m], c.size[m].to(pos.dtype)
    reach = 0.5 * (s[:, None] + s[None])
    cap = torch.minimum(s[:, None], s[None])
    ov = torch.minimum(reach - (p[:, None] - p[None]).abs(), cap).clamp_min(0.0)
    area = ov[..., 0] * ov[..., 1]
    return area.triu(1).sum()


def clamp_to_core(data: HeteroData, mov_pos: torch.Tensor) -> torch.Tensor:
    """Movable macro centres clamped so each macro lies inside the core [-1, 1]^2 (when it fits)."""
    half = 0.5 * data["cell"].size[data["cell"].movable].to(mov_pos.dtype)
    lo = (-1.0 + half).clamp(max=0.0)
    hi = (1.0 - half).clamp(min=0.0)
    return torch.maximum(torch.minimum(mov_pos, hi), lo)
