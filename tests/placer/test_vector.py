"""Global placement's threaded vector arithmetic (flow.placer.ops.vector, the density's field buffers): the
same bits as torch's reference at every thread count, on a generated design's real global placement."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flow.generate import generate_design
from flow.placer import PlacerParams
from flow.placer.global_place import GlobalPlacer
from flow.placer.nesterov import Nesterov
from flow.placer.ops.vector import nesterov_points, precondition, precondition_torch
from flow.placer.threads import placer_threads

POOL = 3


@pytest.fixture(scope="module")
def placer() -> GlobalPlacer:
    """A generated design's cells in global placement (numba kernels), 40 iterations in: spread, not done."""
    d, ref = generate_design(cells=3000, macros=6, pads=24, seed=13)
    p = d.placement.copy()
    p.fixed_flag[d.macro_mask] = True
    p.x[d.macro_mask], p.y[d.macro_mask] = ref.x[d.macro_mask], ref.y[d.macro_mask]
    gp = GlobalPlacer(d, p, d.cell_mask & ~p.fixed_flag, PlacerParams(kernels="numba", bins_x=128, bins_y=128), seed=0,
                      device=torch.device("cpu"))
    assert gp.backend == "numba" and gp.dens.backend == "numba" and not gp.dens.dense
    with placer_threads(1):
        gp.run(40)
    return gp


def _gradient_parts(gp: GlobalPlacer):
    gwx, gwy, gd, _, _ = gp._grads(gp.v)
    return gd, gwx, gwy


@pytest.mark.parametrize("threads", [1, 2, POOL])
def test_nesterov_points_are_torchs_bits(placer, threads):
    gp = placer
    gd, _, _ = _gradient_parts(gp)
    u = gp.project(gp.v + 0.5 * gd)
    want = nesterov_points(gp.v, gd, u, 0.731, 0.37, gp.lo, gp.hi, "torch")
    with placer_threads(threads):
        got = nesterov_points(gp.v, gd, u, 0.731, 0.37, gp.lo, gp.hi, "numba")
    assert all(torch.equal(a, b) for a, b in zip(want, got, strict=True))
    assert bool((got[0] >= gp.lo).all() and (got[1] <= gp.hi).all())


@pytest.mark.parametrize("threads", [1, 2, POOL])
def test_preconditioned_gradient_is_torchs_bits(placer, threads):
    gp = placer
    gd, gwx, gwy = _gradient_parts(gp)
    lam = gp.density_weight * 3.7
    want = precondition_torch(gd.clone(), gwx, gwy, gp.pins_all, gp.pre_area, lam)
    with placer_threads(threads):
        got = precondition(gd.clone(), gwx, gwy, gp.pins_all, gp.pre_area, lam, "numba")
    assert torch.equal(want, got)
    assert bool(torch.isfinite(got).all()) and float(got.abs().sum()) > 0


@pytest.mark.parametrize("threads", [1, POOL])
def test_density_field_buffers_are_torchs_bits(placer, threads):
    dens = placer.dens
    buf = torch.rand(2 * dens.region, generator=torch.Generator().manual_seed(3))
    with placer_threads(threads):
        got = dens._fields(buf, False)
    dens.backend = "torch"
    try:
        want = dens._fields(buf, False)
    finally:
        dens.backend = "numba"
    assert got[0] is None and all(torch.equal(a, b) for a, b in zip(want[1:], got[1:], strict=True))


def test_nesterov_with_the_fused_points_takes_the_reference_steps(placer):
    """Ten steps with the kernel's points and ten with `project` alone: the same iterates, bit for bit."""
    gp = placer
    runs = []
    for points in (gp._points, None):
        opt = Nesterov(gp.v.clone(), gp._grad_fn, gp.project, init_step=0.1 * gp.bin_size, points=points)
        with placer_threads(2):
            for _ in range(10):
                opt.step()
        runs.append((opt.u.clone(), opt.alpha))
    assert torch.equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]
    assert not np.array_equal(runs[0][0].numpy(), gp.v.numpy())
