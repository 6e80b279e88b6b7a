"""Std-cell clustering for cell-aware guidance, on generated designs and ICCAD04 ibm01."""

from __future__ import annotations

import numpy as np
import pytest

from flow.design import CELL
from flow.metrics import hpwl
from macrodiff.clusters import cluster_design, default_cluster_count


def test_every_cell_in_one_cluster_and_area_kept(small_design):
    d = small_design
    cd = cluster_design(d, clusters=40, seed=0)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    assert np.array_equal(cd.cells, cells)
    assert cd.num_clusters <= 40 and cd.num_clusters >= 30
    c = cd.design
    cl = cd.cluster_nodes
    area_cl = float((c.width[cl] * c.height[cl]).sum())
    assert area_cl == pytest.approx(float((d.width[cells] * d.height[cells]).sum()), rel=1e-9)
    # macros and pads keep their geometry and centres
    kept = np.flatnonzero(cd.node_of >= 0)
    k = cd.node_of[kept]
    w, h = d.oriented_size()
    assert np.allclose(c.width[k], w[kept]) and np.allclose(c.height[k], h[kept])
    assert np.allclose(c.placement.x[k] + 0.5 * c.width[k], d.placement.x[kept] + 0.5 * w[kept])
    assert (d.kind[kept] != CELL).any() and cd.num_kept == len(kept)


def test_nets_fold_to_distinct_nodes(small_design):
    cd = cluster_design(small_design, clusters=40, seed=0)
    c = cd.design
    deg = c.net_degree
    assert (deg >= 2).all()
    net = c.pin_net
    pairs = {(int(n), int(v)) for n, v in zip(net, c.pin_node, strict=True) if v >= cd.num_kept}
    assert len(pairs) == int((c.pin_node >= cd.num_kept).sum())  # one pin per (net, cluster)
    assert (c.pin_dx[c.pin_node >= cd.num_kept] == 0).all()
    # clusters at their cells' centroid: the folded netlist is shorter than the full one
    assert hpwl(c) < hpwl(small_design)


def test_partition_keeps_connected_cells_together(small_design):
    """METIS on the clique model cuts fewer nets than a random assignment of the same sizes."""
    d = small_design
    cd = cluster_design(d, clusters=40, seed=0)
    rng = np.random.default_rng(0)
    label = np.full(d.num_nodes, -1)
    label[cd.cells] = cd.cell_cluster
    shuffled = label.copy()
    shuffled[cd.cells] = rng.permutation(cd.cell_cluster)

    def cut(lab):
        pl = lab[d.pin_node]
        net = d.pin_net
        ok = pl >= 0
        u = np.unique(np.stack([net[ok], pl[ok]], 1), axis=0)
        return int((np.bincount(u[:, 0], minlength=d.num_nets) > 1).sum())

    assert cut(label) < 0.8 * cut(shuffled)


def test_default_count():
    assert default_cluster_count(12000) == 2400
    assert default_cluster_count(100) == 64
    assert default_cluster_count(30) == 30
    assert default_cluster_count(10**6) == 4000


def test_ibm01_clusters(ibm01):
    cd = cluster_design(ibm01)
    want = default_cluster_count(len(cd.cells))
    assert 0.95 * want <= cd.num_clusters <= want
    assert cd.design.num_nodes == cd.num_kept + cd.num_clusters
