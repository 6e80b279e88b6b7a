"""Std cells folded into clusters by connectivity: a small mixed-size netlist for cell-aware guidance.

The movable std cells are partitioned with METIS (``pymetis``) on the clique model of their nets
(nets of at most ``clique_limit`` cells, edge weight 1 / (k - 1) for k cells). Each cluster becomes
one square node of the summed cell area with every pin at its centre; macros, pads and every other
node keep their geometry (orientation applied, so the clustered design has every node in N). A net
keeps one pin per cluster and is dropped when fewer than two distinct nodes remain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from flow.design import Design, Placement
from flow.metrics.hpwl import oriented_offsets
from macrodiff.errors import MacroDiffError


@dataclass
class ClusteredDesign:
    """``design``: the clustered netlist; ``node_of`` maps each original non-cell node to its index
    there (-1 for std cells); clusters are nodes ``num_kept ..``; ``cell_cluster`` per original cell."""

    design: Design
    node_of: np.ndarray
    num_kept: int
    cell_cluster: np.ndarray  # cluster index of every movable std cell (order of ``cells``)
    cells: np.ndarray  # original indices of the movable std cells

    @property
    def num_clusters(self) -> int:
        return self.design.num_nodes - self.num_kept

    @property
    def cluster_nodes(self) -> np.ndarray:
        return np.arange(self.num_kept, self.design.num_nodes)


def default_cluster_count(num_cells: int) -> int:
    """About 5 cells a cluster, between 64 and 4,000 clusters (never more than the cells). Tried on
    ibm06 (guidance alone, seed 0; final HPWL after the flow): 2,000 clusters 6.27e6, 4,000 5.94e6."""
    return int(min(num_cells, max(64, min(4000, num_cells // 5))))


def clique_graph(design: Design, cells: np.ndarray, clique_limit: int = 16) -> sparse.csr_matrix:
    """Symmetric weighted adjacency among ``cells`` (clique model of the nets' cell pins)."""
    local = np.full(design.num_nodes, -1, dtype=np.int64)
    local[cells] = np.arange(len(cells))
    pin_loc = local[design.pin_node]
    keep = pin_loc >= 0
    net = design.pin_net[keep]
    loc = pin_loc[keep]
    k = np.bincount(net, minlength=design.num_nets)
    rows, cols, vals = [], [], []
    for deg in range(2, clique_limit + 1):
        sel = k[net] == deg
        if not sel.any():
            continue
        members = loc[sel].reshape(-1, deg)  # pins of a net are contiguous (CSR order)
        i, j = np.triu_indices(deg, 1)
        rows.append(members[:, i].ravel())
        cols.append(members[:, j].ravel())
        vals.append(np.full(rows[-1].shape, 1.0 / (deg - 1)))
    n = len(cells)
    if not rows:
        return sparse.csr_matrix((n, n))
    r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    off = r != c
    a = sparse.coo_matrix((v[off], (r[off], c[off])), shape=(n, n)).tocsr()
    return (a + a.T).tocsr()


def partition(adj: sparse.csr_matrix, parts: int, seed: int = 0) -> np.ndarray:
    """METIS k-way partition of a weighted graph (integer weights, 1 unit = 1/60 of a 2-pin edge)."""
    import pymetis

    n = adj.shape[0]
    if parts <= 1 or n <= parts:
        return np.arange(n) if n <= parts else np.zeros(n, dtype=np.int64)
    adj = adj.tocsr()
    adj.sort_indices()
    w = np.maximum(1, np.rint(adj.data * 60)).astype(np.int64)
    opts = pymetis.Options(seed=int(seed))
    csr = pymetis.CSRAdjacency(adj.indptr.astype(np.int64), adj.indices.astype(np.int64))
    _, membership = pymetis.part_graph(parts, csr, eweights=w, options=opts)
    labels = np.asarray(membership, dtype=np.int64)
    _, labels = np.unique(labels, return_inverse=True)  # drop empty parts
    return labels


def cluster_design(design: Design, placement: Placement | None = None, *, clusters: int | None = None,
                   seed: int = 0, clique_limit: int = 16) -> ClusteredDesign:
    """The clustered netlist of ``design`` (positions of kept nodes from ``placement``)."""
    d = design
    p = d.placement if placement is None else placement
    cells = np.flatnonzero(d.cell_mask & d.movable)
    if len(cells) == 0:
        raise MacroDiffError(f"{d.name}: no movable std cells to cluster")
    n_cl = default_cluster_count(len(cells)) if clusters is None else int(clusters)
    if n_cl < 1:
        raise MacroDiffError(f"{d.name}: cluster count must be >= 1, got {n_cl}")
    label = partition(clique_graph(d, cells, clique_limit), n_cl, seed)
    n_cl = int(label.max()) + 1
    kept = np.flatnonzero(~np.isin(np.arange(d.num_nodes), cells))
    node_of = np.full(d.num_nodes, -1, dtype=np.int64)
    node_of[kept] = np.arange(len(kept))
    new_node = node_of.copy()
    new_node[cells] = len(kept) + label

    w, h = d.oriented_size(p.orient)
    area = np.bincount(label, weights=d.width[cells] * d.height[cells], minlength=n_cl)
    side = np.sqrt(np.maximum(area, 1e-12))
    ox, oy = oriented_offsets(d.pin_dx, d.pin_dy, p.orient[d.pin_node])
    is_cell_pin = new_node[d.pin_node] >= len(kept)
    ox = np.where(is_cell_pin, 0.0, ox)
    oy = np.where(is_cell_pin, 0.0, oy)
    pin_new = new_node[d.pin_node]
    net = d.pin_net
    # one pin per (net, cluster); macro and pad pins all kept
    key = net * (len(kept) + n_cl) + pin_new  # (net, node) as one integer
    first = np.ones(len(key), dtype=bool)
    cl_pins = np.flatnonzero(is_cell_pin)
    _, uniq = np.unique(key[cl_pins], return_index=True)
    first[cl_pins] = False
    first[cl_pins[uniq]] = True
    # nets with fewer than two distinct nodes after folding carry no wirelength
    n_all = len(kept) + n_cl
    nodes_per_net = np.bincount(np.unique(key[first]) // n_all, minlength=d.num_nets)
    keep_net = nodes_per_net >= 2
    sel = first & keep_net[net]
    new_net_id = np.cumsum(keep_net) - 1
    counts = np.bincount(new_net_id[net[sel]], minlength=int(keep_net.sum()))

    cx = (p.x[kept] + 0.5 * w[kept]) if len(kept) else np.zeros(0)
    cy = (p.y[kept] + 0.5 * h[kept]) if len(kept) else np.zeros(0)
    cl_cx = np.bincount(label, weights=p.x[cells] + 0.5 * w[cells], minlength=n_cl) / np.bincount(label, minlength=n_cl)
    cl_cy = np.bincount(label, weights=p.y[cells] + 0.5 * h[cells], minlength=n_cl) / np.bincount(label, minlength=n_cl)
    width = np.concatenate([w[kept], side])
    height = np.concatenate([h[kept], side])
    x = np.concatenate([cx, cl_cx]) - 0.5 * width
    y = np.concatenate([cy, cl_cy]) - 0.5 * height
    fixed_flag = np.concatenate([p.fixed_flag[kept], np.zeros(n_cl, dtype=bool)])
    placement_c = Placement(x, y, np.zeros(n_all, dtype=np.int8), fixed_flag)
    names = np.concatenate([d.node_names[kept], np.array([f"cluster_{i}" for i in range(n_cl)], dtype=object)])
    cd = Design.without_nets(f"{d.name}_clustered", names, width, height,
                             np.concatenate([d.terminal[kept], np.zeros(n_cl, dtype=bool)]),
                             np.concatenate([d.terminal_ni[kept], np.zeros(n_cl, dtype=bool)]), d.rows, placement_c)
    cd.net_names = d.net_names[keep_net]
    cd.net_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    cd.pin_node = pin_new[sel]
    cd.pin_dx, cd.pin_dy = ox[sel], oy[sel]
    cd.pin_dir = d.pin_dir[sel]
    cd.net_weight = d.net_weight[keep_net]
    return ClusteredDesign(cd, node_of, len(kept), label, cells)

