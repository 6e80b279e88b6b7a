"""Graph construction: types, features, centre-relative pin geometry, batching with masks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flow.design import MACRO, PAD
from flow.metrics import pin_positions
from macrodiff.errors import MacroDiffError
from macrodiff.graph import C2N, N2C, build_graph, collate, dense_movable, placement_from_positions
from macrodiff.model import MacroDiffModel


def test_graph_nodes_edges_features(small_design):
    d = small_design
    g = build_graph(d)
    n_cells = int(np.isin(d.kind, (MACRO, PAD)).sum())
    assert g["cell"].num_nodes == n_cells
    assert g["cell"].size.shape == (n_cells, 2) and g["cell"].pos.shape == (n_cells, 2)
    assert int(g["cell"].movable.sum()) == int((d.macro_mask & d.movable).sum())
    # every net in the graph touches a macro; degree = [pins in graph, total pins]
    net_ids = g["net"].net_id.numpy()
    assert (g["net"].degree[:, 0] <= g["net"].degree[:, 1]).all()
    assert np.array_equal(g["net"].degree[:, 1].numpy(), d.net_degree[net_ids])
    src = g[C2N].edge_index[0]
    assert g["cell"].is_macro[src].any()
    assert torch.equal(g[N2C].edge_index, g[C2N].edge_index.flip(0))
    assert g["cell"].pos[g["cell"].movable].abs().max() <= 1.0 + 1e-6


def test_pin_offsets_are_centre_relative(small_design):
    """Graph pin = centre + offset reproduces the flow's exact pin positions (not lower-left + offset)."""
    d = small_design
    g = build_graph(d)
    xl, yl, cw, ch = g.core_box[0].tolist()
    src, _ = g[C2N].edge_index
    pins = g["cell"].pos[src].double() + g[C2N].edge_attr.double()
    px = xl + (pins[:, 0].numpy() + 1) * cw / 2
    py = yl + (pins[:, 1].numpy() + 1) * ch / 2
    fx, fy = pin_positions(d)
    nodes = g["cell"].node[src].numpy()
    # the graph's pins of each node, as a set, equal the flow's pins of that node on graph nets
    gp = sorted(zip(nodes, np.round(px, 2), np.round(py, 2), strict=True))
    keep = np.isin(d.pin_net, g["net"].net_id.numpy()) & np.isin(d.kind[d.pin_node], (MACRO, PAD))
    fp = sorted(zip(d.pin_node[keep], np.round(fx[keep], 2), np.round(fy[keep], 2), strict=True))
    assert len(gp) == len(fp)
    assert np.allclose(np.array(gp, float), np.array(fp, float), atol=0.05)


def test_positions_round_trip(small_design):
    d = small_design
    g = build_graph(d)
    p = placement_from_positions(d, g, g["cell"].pos[g["cell"].movable])
    mov = d.macro_mask & d.movable
    assert np.allclose(p.x[mov], d.placement.x[mov], atol=1e-3)
    assert np.array_equal(p.x[~mov], d.placement.x[~mov])
    with pytest.raises(MacroDiffError):
        placement_from_positions(d, g, np.full((int(mov.sum()), 2), np.nan))


def test_batching_pads_and_masks(small_design, other_design, tiny_config):
    ga, gb = build_graph(small_design), build_graph(other_design)
    ma, mb = int(ga["cell"].movable.sum()), int(gb["cell"].movable.sum())
    batch = collate([ga, gb])
    dense, mask = dense_movable(batch, torch.ones(ma + mb, 3))
    assert dense.shape == (2, max(ma, mb), 3)
    assert mask.sum(1).tolist() == [ma, mb]
    assert (dense[~mask] == 0).all()
    torch.manual_seed(0)
    model = MacroDiffModel(tiny_config).eval()
    for p in model.parameters():  # non-zero output heads so padding leaks would show
        if (p == 0).all():
            torch.nn.init.normal_(p, std=0.1)
    xa, xb = torch.randn(ma, 2), torch.randn(mb, 2)
    with torch.no_grad():
        alone = model(collate([ga]), xa, torch.tensor([7]))
        both = model(batch, torch.cat([xa, xb]), torch.tensor([7, 150]))
    assert both.shape == (ma + mb, 2)
    assert torch.allclose(alone, both[:ma], atol=1e-4)
