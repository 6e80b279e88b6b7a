"""The MacroDiff+ heterogeneous graph of a design (paper Sec. 3.1, Appendix B).

Node types: ``cell`` (every macro and I/O pad) and ``net`` (every net with a pin on a macro).
Edge types: ``(cell, to, net)`` and its reverse ``(net, rev_to, cell)``, one edge per pin, with the
pin's CENTRE-relative offset (oriented) as edge feature.

Units: positions are macro CENTRES normalized to [-1, 1] by the core (x' = 2 (x - xl) / W - 1),
sizes and pin offsets in the same units (w' = 2 w / W). The model denoises the centres of the
movable macros (``cell.movable``); pads and fixed macros are conditioning.
"""

from __future__ import annotations

import numpy as np
import torch
from torch_geometric.data import Batch, HeteroData
from torch_geometric.utils import to_dense_batch

from flow.design import MACRO, PAD, Design, Placement
from flow.metrics.hpwl import oriented_offsets
from macrodiff.errors import MacroDiffError

C2N = ("cell", "to", "net")
N2C = ("net", "rev_to", "cell")


def core_scale(design: Design) -> tuple[float, float, float, float]:
    """(xl, yl, W, H) of the core; raises if the core is degenerate."""
    xl, yl, xh, yh = design.core
    w, h = xh - xl, yh - yl
    if not (w > 0 and h > 0):
        raise MacroDiffError(f"{design.name}: degenerate core {design.core}")
    return xl, yl, w, h


def build_graph(design: Design, placement: Placement | None = None) -> HeteroData:
    """The graph of ``design`` with ``cell.pos`` taken from ``placement`` (default: the design's).

    Orientation (sizes and pin offsets) comes from the same placement.
    """
    p = design.placement if placement is None else placement
    kind = design.kind
    node_is_cell = np.isin(kind, (MACRO, PAD))
    if not (kind == MACRO).any():
        raise MacroDiffError(f"{design.name}: no macros, nothing for MacroDiff+ to place")
    cell_node = np.flatnonzero(node_is_cell)
    node2cell = np.full(design.num_nodes, -1, dtype=np.int64)
    node2cell[cell_node] = np.arange(len(cell_node))

    pin_net = design.pin_net
    pin_cell = node2cell[design.pin_node]
    macro_pin = kind[design.pin_node] == MACRO
    net_touch = np.bincount(pin_net[macro_pin], minlength=design.num_nets) > 0
    gpin = (pin_cell >= 0) & net_touch[pin_net]
    net_ids = np.flatnonzero(net_touch)
    net2g = np.full(design.num_nets, -1, dtype=np.int64)
    net2g[net_ids] = np.arange(len(net_ids))

    xl, yl, cw, ch = core_scale(design)
    w, h = design.oriented_size(p.orient)
    ox, oy = oriented_offsets(design.pin_dx, design.pin_dy, p.orient[design.pin_node])
    cx = 2.0 * (p.x[cell_node] + 0.5 * w[cell_node] - xl) / cw - 1.0
    cy = 2.0 * (p.y[cell_node] + 0.5 * h[cell_node] - yl) / ch - 1.0
    if not (np.isfinite(cx).all() and np.isfinite(cy).all()):
        bad = cell_node[~(np.isfinite(cx) & np.isfinite(cy))][0]
        raise MacroDiffError(f"{design.name}: node {design.node_names[bad]} has a non-finite position")

    src = pin_cell[gpin]
    dst = net2g[pin_net[gpin]]
    edge_attr = np.stack([2.0 * ox[gpin] / cw, 2.0 * oy[gpin] / ch], axis=1)
    deg_graph = np.bincount(dst, minlength=len(net_ids))
    deg_total = design.net_degree[net_ids]

    data = HeteroData()
    c = data["cell"]
    c.num_nodes = len(cell_node)
    c.size = torch.tensor(np.stack([2.0 * w[cell_node] / cw, 2.0 * h[cell_node] / ch], 1), dtype=torch.float32)
    c.pos = torch.tensor(np.stack([cx, cy], 1), dtype=torch.float32)
    c.is_macro = torch.tensor(kind[cell_node] == MACRO, dtype=torch.bool)
    c.movable = torch.tensor((kind[cell_node] == MACRO) & design.movable[cell_node], dtype=torch.bool)
    c.node = torch.tensor(cell_node, dtype=torch.long)
    n = data["net"]
    n.num_nodes = len(net_ids)
    n.degree = torch.tensor(np.stack([deg_graph, deg_total], 1), dtype=torch.float32)
    n.net_id = torch.tensor(net_ids, dtype=torch.long)
    ei = torch.tensor(np.stack([src, dst]), dtype=torch.long)
    data[C2N].edge_index = ei
    data[C2N].edge_attr = torch.tensor(edge_attr, dtype=torch.float32)
    data[N2C].edge_index = ei.flip(0)
    data[N2C].edge_attr = data[C2N].edge_attr.clone()
    data.chip = torch.tensor([[cw / max(cw, ch), ch / max(cw, ch)]], dtype=torch.float32)
    data.core_box = torch.tensor([[xl, yl, cw, ch]], dtype=torch.float64)
    data.name = design.name
    validate(data)
    return data


def validate(data: HeteroData) -> None:
    """PyG's structural check plus MacroDiff+ invariants; raises MacroDiffError naming the problem."""
    name = getattr(data, "name", "graph")
    try:
        data.validate(raise_on_error=True)
    except ValueError as exc:
        raise MacroDiffError(f"{name}: invalid graph: {exc}") from None
    c, n = data["cell"], data["net"]
    for key, t in (("cell.size", c.size), ("cell.pos", c.pos), ("edge_attr", data[C2N].edge_attr)):
        if not torch.isfinite(t).all():
            raise MacroDiffError(f"{name}: non-finite values in {key}")
    if c.size.shape != (c.num_nodes, 2) or c.pos.shape != (c.num_nodes, 2):
        raise MacroDiffError(f"{name}: cell.size / cell.pos must be [num_cells, 2]")
    if n.degree.shape != (n.num_nodes, 2):
        raise MacroDiffError(f"{name}: net.degree must be [num_nets, 2]")
    if not bool(c.movable.any()):
        raise MacroDiffError(f"{name}: no movable macros")
    if (c.size < 0).any():
        raise MacroDiffError(f"{name}: negative size")
    if not torch.equal(data[N2C].edge_index, data[C2N].edge_index.flip(0)):
        raise MacroDiffError(f"{name}: rev_to edges are not the reverse of to edges")


def collate(graphs: list[HeteroData]) -> Batch:
    """One batch of graphs of any sizes (PyG concatenation; ``cell.batch`` says which graph)."""
    if not graphs:
        raise MacroDiffError("collate: empty list of graphs")
    return Batch.from_data_list(graphs)


def graph_index(batch: HeteroData, node_type: str) -> torch.Tensor:
    """The graph index of every node of a type (zeros for a single, unbatched graph)."""
    store = batch[node_type]
    b = getattr(store, "batch", None)
    if b is None:
        b = torch.zeros(store.num_nodes, dtype=torch.long, device=batch[C2N].edge_index.device)
    return b


def num_graphs(batch: HeteroData) -> int:
    return int(getattr(batch, "num_graphs", 1) or 1)


def dense_movable(batch: HeteroData, values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Pad per-movable-macro ``values`` [M, C] to [B, Lmax, C] with a bool mask (True = real macro)."""
    mov = batch["cell"].movable
    b = graph_index(batch, "cell")[mov]
    return to_dense_batch(values, b, batch_size=num_graphs(batch))


def movable_sizes(batch: HeteroData) -> torch.Tensor:
    return batch["cell"].size[batch["cell"].movable]


def placement_from_positions(design: Design, data: HeteroData, pos: np.ndarray | torch.Tensor,
                             placement: Placement | None = None, orient_n: bool = False) -> Placement:
    """A copy of ``placement`` (default: the design's) with the movable macros at normalized centres ``pos``
    (with ``orient_n`` in orientation N, the orientation a flat mixed-size placement optimised them in)."""
    p = (design.placement if placement is None else placement).copy()
    pos = pos.detach().cpu().numpy() if isinstance(pos, torch.Tensor) else np.asarray(pos)
    mov = data["cell"].movable.numpy()
    nodes = data["cell"].node.numpy()[mov]
    if orient_n:
        p.orient[nodes] = 0
    if pos.shape != (len(nodes), 2):
        raise MacroDiffError(f"{design.name}: expected positions of shape {(len(nodes), 2)}, got {pos.shape}")
    if not np.isfinite(pos).all():
        raise MacroDiffError(f"{design.name}: sampled positions contain NaN/inf")
    xl, yl, cw, ch = core_scale(design)
    w, h = design.oriented_size(p.orient)
    pos = pos.astype(np.float64)
    x = xl + (pos[:, 0] + 1.0) * 0.5 * cw - 0.5 * w[nodes]
    y = yl + (pos[:, 1] + 1.0) * 0.5 * ch - 0.5 * h[nodes]
    # float32 round-off can push a clamped macro a hair outside the core: clip where it fits
    p.x[nodes] = np.clip(x, xl, np.maximum(xl + cw - w[nodes], xl))
    p.y[nodes] = np.clip(y, yl, np.maximum(yl + ch - h[nodes], yl))
    return p
