"""Global placement's netlist numbering (`node_order`): the same problem in another memory order."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flow.errors import FlowError
from flow.generate import generate_design
from flow.placer import PlacerParams, place
from flow.placer.global_place import GlobalPlacer
from flow.placer.netlist import AUTO_NETLIST_ORDER, build_netlist, resolve_order
from flow.placer.ops.wirelength import FlatNets, wirelength_grad
from tests.placer.tiny import tiny_design

CPU = torch.device("cpu")


def _design():
    d, ref = generate_design(cells=2000, macros=6, pads=24, seed=5, name="order")
    d.placement.x[:], d.placement.y[:] = ref.x, ref.y
    return d


def _pin_spread(nl) -> float:
    """The mean over nets of the span of their movable pins' slots: what the kernels' reads jump over."""
    slot, net = nl.pin_slot.numpy(), nl.pin_net.numpy()
    mov = slot < nl.n_mov
    hi = np.full(nl.num_nets, -1)
    lo = np.full(nl.num_nets, nl.n_mov)
    np.maximum.at(hi, net[mov], slot[mov])
    np.minimum.at(lo, net[mov], slot[mov])
    ok = hi >= lo
    return float((hi[ok] - lo[ok]).mean())


def test_netlist_order_is_the_same_problem_with_nearby_pins():
    """Both numberings hold the same nodes, nets, pins and weights: at the same node positions the WA
    operator's HPWL and each node's gradient agree (float64, summed in another order), and the netlist
    order's nets span far fewer slots than a generated design's random numbering."""
    d = _design()
    movable = d.cell_mask & d.movable
    nets = {o: build_netlist(d, d.placement, movable, ignore_degree=100, device=CPU, dtype=torch.float64, order=o)
            for o in ("design", "netlist")}
    a, b = nets["design"], nets["netlist"]
    assert np.array_equal(a.mov_idx, np.flatnonzero(movable)) and np.array_equal(b.mov_sorted, a.mov_idx)
    assert sorted(b.rank_slot) == list(range(b.n_mov)) and not np.array_equal(b.mov_idx, a.mov_idx)
    assert a.num_nets == b.num_nets and len(a.pin_slot) == len(b.pin_slot)
    assert float(a.net_weight.sum()) == float(b.net_weight.sum())
    cx = torch.as_tensor(d.placement.x[a.mov_idx] + 0.5 * d.width[a.mov_idx])
    cy = torch.as_tensor(d.placement.y[a.mov_idx] + 0.5 * d.height[a.mov_idx])
    in_b = torch.as_tensor(np.argsort(b.rank_slot))  # design rank of each of b's slots
    ga = wirelength_grad(FlatNets(a, "numba"), cx, cy, 50.0)
    gb = wirelength_grad(FlatNets(b, "numba"), cx[in_b], cy[in_b], 50.0)
    assert ga[3] == pytest.approx(gb[3], rel=1e-12)
    assert torch.allclose(ga[1][in_b], gb[1], rtol=1e-9, atol=1e-9)
    assert torch.allclose(ga[2][in_b], gb[2], rtol=1e-9, atol=1e-9)
    assert _pin_spread(b) < 0.25 * _pin_spread(a)
    slot, net = b.pin_slot.numpy(), b.pin_net.numpy()
    first = np.full(b.num_nets, b.n_mov)
    np.minimum.at(first, net[slot < b.n_mov], slot[slot < b.n_mov])
    assert (np.diff(net) >= 0).all() and (np.diff(first) >= 0).all()  # pins by net, nets by their first slot


def test_the_hook_api_and_the_result_stay_in_design_order():
    """A placer numbered by the netlist selects, moves and returns nodes by their design indices."""
    d = _design()
    movable = d.cell_mask & d.movable
    gp = GlobalPlacer(d, d.placement, movable, PlacerParams(node_order="netlist", max_iterations=40), seed=0,
                      device=CPU)
    assert np.array_equal(gp.movable_nodes, np.flatnonzero(movable))
    gp.run(40)
    res = gp.result()
    assert np.array_equal(res.mov_idx, np.flatnonzero(movable))
    centres = gp.positions(gp.select(res.mov_idx))
    assert np.allclose(centres[0], res.x + 0.5 * d.width[movable], atol=1e-3)
    some = res.mov_idx[::7]
    gp.move(gp.select(some), centres[0, ::7] + 1.0, centres[1, ::7])
    assert np.allclose(gp.positions(gp.select(some))[0], centres[0, ::7] + 1.0, atol=1e-3)
    with pytest.raises(FlowError, match="is not movable"):
        gp.select([int(np.flatnonzero(~movable)[0])])


def test_a_netlist_ordered_placement_is_as_good_and_legal():
    """The whole placer with either numbering: legal, HPWL within 1 % (another float32 sum order
    gives another trajectory, not a worse one)."""
    d = tiny_design(cells=400, macros=3, pads=12, util=0.6, seed=2)
    res = {o: place(d, params=PlacerParams(node_order=o, dp_rounds=2), seed=0) for o in ("design", "netlist")}
    assert res["design"].legal and res["netlist"].legal
    assert res["netlist"].hpwl == pytest.approx(res["design"].hpwl, rel=0.01)


def test_auto_numbers_large_problems_by_the_netlist():
    assert resolve_order("auto", AUTO_NETLIST_ORDER - 1) == "design"
    assert resolve_order("auto", AUTO_NETLIST_ORDER) == "netlist"
    assert resolve_order("design", 10**7) == "design"
    with pytest.raises(FlowError, match="node_order"):
        PlacerParams(node_order="random")
