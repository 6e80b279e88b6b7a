"""Each operator's numba kernel against its reference path (flow.placer.ops): global placement's torch (to
float32 rounding), legalization's and detailed placement's numpy (the same moves, bit for bit); and the one
rule that picks a backend."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flow.errors import FlowError
from flow.metrics import hpwl
from flow.metrics.legality import check_legality
from flow.placer import PlacerParams, place
from flow.placer.netlist import build_netlist
from flow.placer.ops.backend import pick_backend
from flow.placer.ops.wirelength import FlatNets, wirelength_grad
from tests.placer.tiny import tiny_design


def _netlist(d, dtype):
    mov = d.cell_mask & d.movable
    return build_netlist(d, d.placement, mov, ignore_degree=100, device=torch.device("cpu"), dtype=dtype)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("gamma", [50.0, 2.0])
def test_numba_wirelength_matches_the_torch_path(dtype, gamma):
    d = tiny_design(cells=400, macros=2, pads=20, seed=5)
    nl = _netlist(d, dtype)
    nl.net_weight[::3] = 2.5  # weighted nets take the weighted path of both
    a, b = FlatNets(nl), FlatNets(nl, "numba")
    assert b.backend == "numba"
    rng = np.random.default_rng(0)
    cx = torch.as_tensor(rng.uniform(0, 120, nl.n_mov), dtype=dtype)
    cy = torch.as_tensor(rng.uniform(0, 160, nl.n_mov), dtype=dtype)
    va, gxa, gya, ha = wirelength_grad(a, cx, cy, gamma)
    vb, gxb, gyb, hb = wirelength_grad(b, cx, cy, gamma)
    tol = 1e-4 if dtype == torch.float32 else 1e-10
    assert float(vb) == pytest.approx(float(va), rel=tol) and hb == pytest.approx(ha, rel=tol)
    scale = float(gxa.abs().max())
    assert float((gxa - gxb).abs().max()) <= tol * scale and float((gya - gyb).abs().max()) <= tol * scale


def test_place_with_the_numba_kernel_is_legal_and_as_good():
    d = tiny_design(cells=800, macros=2, pads=24, rows=24, sites=160, seed=2)
    ref = place(d, seed=0, params=PlacerParams(detailed=False))
    res = place(d, seed=0, params=PlacerParams(detailed=False, kernels="numba"))
    assert check_legality(d, res.placement).legal
    assert hpwl(d, res.placement) == pytest.approx(hpwl(d, ref.placement), rel=0.03)


def test_unknown_kernel_is_a_clear_error():
    d = tiny_design(cells=50, macros=1, pads=6, seed=1)
    with pytest.raises(FlowError, match="placer kernels 'fast'"):
        FlatNets(_netlist(d, torch.float32), "fast")
    with pytest.raises(FlowError, match="placer kernels 'fast'"):
        pick_backend("fast", 100, stage="global")
    with pytest.raises(FlowError, match="CPU only"):
        pick_backend("numba", 100, stage="global", device="cuda")


def test_the_backend_is_picked_by_the_choice_and_the_size():
    """auto: numba from 10,000 movable nodes in global placement and 5,000 cells in the cell stages, on the
    CPU; "torch": each stage's other backend (torch in global placement, numpy in the cell stages)."""
    assert [pick_backend("auto", n, stage="global") for n in (9_999, 10_000)] == ["torch", "numba"]
    assert [pick_backend("auto", n, stage="cells") for n in (4_999, 5_000)] == ["numpy", "numba"]
    assert pick_backend("auto", 10**6, stage="global", device="cuda") == "torch"
    assert [pick_backend("torch", 10**6, stage=s) for s in ("global", "cells")] == ["torch", "numpy"]
    assert [pick_backend("numba", 1, stage=s) for s in ("global", "cells")] == ["numba", "numba"]


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_numba_density_matches_the_torch_path(dtype):
    """Same maps (movable and fillers), same gradient, for nodes of every stencil size, some past the core."""
    from flow.placer.ops.density import ElectroDensity

    rng = np.random.default_rng(3)
    n, n_real = 600, 450
    w = torch.as_tensor(np.r_[rng.uniform(0.5, 3, 400), rng.uniform(5, 40, 50), np.full(150, 2.0)], dtype=dtype)
    h = torch.as_tensor(np.r_[np.full(400, 1.0), rng.uniform(5, 30, 50), np.full(150, 1.0)], dtype=dtype)
    core, boxes = (0.0, 0.0, 100.0, 80.0), np.array([[10.0, 10.0, 30.0, 25.0]])
    maps = [ElectroDensity(core, 32, 32, 1.0, boxes, torch.device("cpu"), dtype, backend=k) for k in ("torch", "numba")]
    for m in maps:
        m.set_nodes(w, h, n_real)
    v = torch.as_tensor(np.stack([rng.uniform(-5, 105, n), rng.uniform(-5, 85, n)]), dtype=dtype)
    (ea, ga, ma), (eb, gb, mb) = (m.energy_grad_v(v, energy=True) for m in maps)
    tol = 1e-4 if dtype == torch.float32 else 1e-10
    assert eb == pytest.approx(ea, rel=tol)
    assert torch.allclose(mb, ma, rtol=tol, atol=tol * float(ma.abs().max()))
    assert float((ga - gb).abs().max()) <= tol * float(ga.abs().max())


def test_numba_ism_costs_make_the_same_moves():
    """Detailed placement's independent-set matching with the numba costs moves the same cells the same
    way as the numpy path (same costs up to rounding, same assignments)."""
    from flow.placer.detailed import DetailedPlacer

    d = tiny_design(cells=900, macros=2, pads=24, rows=24, sites=160, seed=6)
    legal = place(d, seed=0, params=PlacerParams(detailed=False)).placement
    cells = np.flatnonzero(d.cell_mask & d.movable)
    dps = [DetailedPlacer(d, legal, cells, seed=1, backend=k) for k in ("numpy", "numba")]
    moved = [dp.ism(16) for dp in dps]
    assert moved[0] > 0 and moved[0] == moved[1]
    assert np.array_equal(dps[0].x, dps[1].x) and np.array_equal(dps[0].y, dps[1].y)


def test_numba_independent_sets_are_the_same():
    from flow.placer.ops.cellnets import CellNets
    from flow.placer.ops.independent import luby_numba, luby_numpy

    d = tiny_design(cells=900, macros=2, pads=24, rows=24, sites=160, seed=7)
    cells = np.flatnonzero(d.cell_mask & d.movable)
    rng = np.random.default_rng(0)
    group = np.full(d.num_nodes, -1)
    group[cells] = rng.integers(0, 300, len(cells))
    nl = CellNets(d, d.placement, cells)
    prio = np.random.default_rng(5).permutation(300).astype(np.int64)
    out = [luby(nl, group, 300, prio, r) for r in (1, 3) for luby in (luby_numpy, luby_numba)]
    assert out[0].any() and np.array_equal(out[0], out[1]) and np.array_equal(out[2], out[3])


def _placers(seed: int):
    from flow.placer.detailed import DetailedPlacer

    d = tiny_design(cells=900, macros=2, pads=24, rows=24, sites=160, seed=seed)
    legal = place(d, seed=0, params=PlacerParams(detailed=False)).placement
    cells = np.flatnonzero(d.cell_mask & d.movable)
    return d, legal, cells, [DetailedPlacer(d, legal, cells, seed=1, backend=k) for k in ("numpy", "numba")]


def _same_xy(dps) -> bool:
    return np.array_equal(dps[0].x, dps[1].x) and np.array_equal(dps[0].y, dps[1].y)


def test_numba_others_bbox_is_the_same():
    d, _, cells, dps = _placers(6)
    moving = np.zeros(d.num_nodes, bool)
    moving[cells[::3]] = True
    moving[np.flatnonzero(d.net_degree == 2)[:5]] = True  # some nets with no other pin: +inf/-inf
    a, b = (dp._bbox(moving) for dp in dps)
    assert all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))
    assert dps[0].hpwl() == dps[1].hpwl()


def test_numba_rows_are_the_same():
    """The first call sorts from scratch, later ones start from the last order and segments."""
    _, _, _, dps = _placers(6)
    rng = np.random.default_rng(2)
    for step in range(3):
        a, b = (dp._rows() for dp in dps)
        assert all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))
        some = rng.choice(len(dps[0].cells), 60, replace=False)
        x = 3.0 if step == 0 else rng.uniform(0, 150, 60)  # ties in x: the stable order
        y = rng.choice(np.unique(dps[0].y[dps[0].cells]), 60)  # other rows
        for dp in dps:
            dp.x[dp.cells[some]], dp.y[dp.cells[some]] = x, y


@pytest.mark.parametrize("seed", [6, 8])
def test_numba_shift_medians_and_global_moves_make_the_same_moves(seed):
    _, _, _, dps = _placers(seed)
    moved = [dp.shift() for dp in dps]
    assert moved[0] > 0 and moved[0] == moved[1] and _same_xy(dps)
    moved = [(dp.global_move(), dp.global_swap()) for dp in dps]  # medians in x and y, pair costs
    assert moved[0][0] > 0 and moved[0] == moved[1] and _same_xy(dps)


def test_numba_detailed_place_makes_the_same_moves():
    from flow.placer.detailed import detailed_place

    d, legal, cells, _ = _placers(7)
    for window in (2, 3):
        (pa, sa), (pb, sb) = (detailed_place(d, legal, cells, PlacerParams(kernels=k, dp_reorder_window=window),
                                             rounds=2) for k in ("torch", "numba"))
        assert sa.moves == sb.moves and sa.hpwl_after == sb.hpwl_after
        assert np.array_equal(pa.x, pb.x) and np.array_equal(pa.y, pb.y)
