"""Wirelength and density operators: analytic gradients against autograd / finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from flow.placer.netlist import build_netlist
from flow.placer.ops.dct import Spectral1D, _dct, _synth
from flow.placer.ops.density import ElectroDensity
from flow.placer.ops.wirelength import FlatNets, WAWirelength, wa_flat, wirelength_grad
from tests.placer.tiny import tiny_design


def _wa_reference(p: torch.Tensor, seg: torch.Tensor, n: int, gamma: float) -> torch.Tensor:
    total = p.new_zeros(())
    for s in range(n):
        x = p[seg == s]
        a, b = torch.exp((x - x.max().detach()) / gamma), torch.exp((x.min().detach() - x) / gamma)
        total = total + (x * a).sum() / a.sum() - (x * b).sum() / b.sum()
    return total


def test_wa_gradient_matches_autograd():
    torch.manual_seed(0)
    p = (torch.rand(40, dtype=torch.float64) * 50).requires_grad_(True)
    seg = torch.arange(40) // 5
    n = 8
    ref = _wa_reference(p, seg, n, 3.0)
    ref.backward()
    val, g, hp = wa_flat(p.detach(), seg, n, 3.0)
    assert abs(float(val) - float(ref.detach())) < 1e-9 * max(1.0, abs(float(ref.detach())))
    assert torch.allclose(g, p.grad, atol=1e-10)
    # WA is a lower bound of the HPWL that tends to it as gamma -> 0
    _, _, hp = wa_flat(p.detach(), seg, n, 1e-3)
    assert float(val) <= float(hp) + 1e-9


def test_wa_autograd_function_and_finite_differences():
    torch.manual_seed(1)
    p = (torch.rand(12, 2, dtype=torch.float64) * 10).requires_grad_(True)
    seg = torch.tensor([0, 0, 0, 1, 1, 2, 2, 2, 2, 3, 3, 3])
    WAWirelength.apply(p, seg, 4, 1.5).backward()
    eps = 1e-6
    for i, j in [(0, 0), (4, 1), (8, 0), (11, 1)]:
        q = p.detach().clone()
        q[i, j] += eps
        up = _wa_reference(q[:, 0], seg, 4, 1.5) + _wa_reference(q[:, 1], seg, 4, 1.5)
        q[i, j] -= 2 * eps
        dn = _wa_reference(q[:, 0], seg, 4, 1.5) + _wa_reference(q[:, 1], seg, 4, 1.5)
        assert abs(float((up - dn) / (2 * eps)) - float(p.grad[i, j])) < 1e-6


def test_netlist_wirelength_gradient_vs_finite_differences():
    d = tiny_design(cells=60, macros=1, pads=6, seed=3)
    mov = d.cell_mask & d.movable
    nl = build_netlist(d, d.placement, mov, ignore_degree=100, device=torch.device("cpu"), dtype=torch.float64)
    fn = FlatNets(nl)
    w = nl.mov_w.numpy()
    cx = torch.as_tensor(d.placement.x[nl.mov_idx] + 0.5 * w)
    cy = torch.as_tensor(d.placement.y[nl.mov_idx] + 5.0)
    val, gx, gy, _ = wirelength_grad(fn, cx, cy, 2.0)
    eps = 1e-5
    for i in (0, 7, 31):
        c2 = cx.clone()
        c2[i] += eps
        up = wirelength_grad(fn, c2, cy, 2.0)[0]
        c2[i] -= 2 * eps
        dn = wirelength_grad(fn, c2, cy, 2.0)[0]
        assert abs(float((up - dn) / (2 * eps)) - float(gx[i])) < 1e-5 * max(1.0, abs(float(gx[i])))


def test_fft_transforms_match_matrices():
    for dt, tol in ((torch.float64, 1e-9), (torch.float32, 2e-4)):
        for n in (16, 256):
            t = Spectral1D(n, torch.device("cpu"), dt)
            x = torch.randn(3, n, dtype=dt)
            i = torch.arange(n, dtype=torch.float64)
            c = torch.cos(math.pi * i.view(-1, 1) * (2 * i + 1) / (2 * n)).to(dt)
            s = torch.sin(math.pi * i.view(-1, 1) * (2 * i + 1) / (2 * n)).to(dt)
            scale = float((x @ c).abs().max())
            assert float((t.dct(x) - x @ c.T).abs().max()) < tol * scale
            assert float((t.cos_synth(x) - x @ c).abs().max()) < tol * scale
            assert float((t.sin_synth(x) - x @ s).abs().max()) < tol * scale
            assert float((t.dct(x.T.contiguous().T) - x @ c.T).abs().max()) < tol * scale


def test_spectral_transforms_match_matrices():
    n = 16
    x = torch.randn(3, n, dtype=torch.float64)
    i = torch.arange(n, dtype=torch.float64)
    c = torch.cos(math.pi * i.view(-1, 1) * (2 * i + 1) / (2 * n))
    s = torch.sin(math.pi * i.view(-1, 1) * (2 * i + 1) / (2 * n))
    assert torch.allclose(_dct(x), x @ c.T, atol=1e-10)
    assert torch.allclose(_synth(x, False), x @ c, atol=1e-10)
    assert torch.allclose(_synth(x, True), x @ s, atol=1e-10)


def test_density_field_is_the_potential_gradient():
    """The field from the spectral solve equals the (spectral) derivative of the potential: check
    the analytic density gradient against autograd of the discrete energy 1/2 sum q psi."""
    dt = torch.float64
    dens = ElectroDensity((0.0, 0.0, 64.0, 64.0), 32, 32, 1.0, np.array([[40.0, 40.0, 56.0, 60.0]]),
                          torch.device("cpu"), dt)
    rng = np.random.default_rng(0)
    n = 30
    w = torch.as_tensor(rng.uniform(3, 9, n), dtype=dt)
    h = torch.as_tensor(rng.uniform(3, 9, n), dtype=dt)
    dens.set_nodes(w, h)
    cx = torch.as_tensor(rng.uniform(10, 50, n), dtype=dt)
    cy = torch.as_tensor(rng.uniform(10, 50, n), dtype=dt)
    e, gx, gy, _ = dens.energy_grad(cx, cy, energy=True)
    assert e is not None and e > 0
    # autograd of the discrete energy: psi is linear in q, dE/dq = psi, q(x) piecewise linear
    cxa, cya = cx.clone().requires_grad_(True), cy.clone().requires_grad_(True)
    q = dens.charge_map(cxa, cya) + dens.fixed_t
    _, _, psi = dens.solve((q / dens.bin_area).detach(), potential=True)
    (q * psi).sum().backward()
    g_auto = torch.cat([cxa.grad, cya.grad])
    g_ours = torch.cat([gx, gy])
    cos = float(g_auto @ g_ours / (g_auto.norm() * g_ours.norm()))
    assert cos > 0.97, cos
    ratio = float(g_ours.norm() / g_auto.norm())
    assert 0.8 < ratio < 1.25, ratio
    # moving a cell along minus its gradient lowers the energy
    k = int(torch.argmax(gx.abs()))
    c2 = cx.clone()
    c2[k] -= 0.2 * torch.sign(gx[k])
    e2, *_ = dens.energy_grad(c2, cy, energy=True)
    assert e2 < e


@pytest.mark.parametrize("scipy_passes", [True, False])
@pytest.mark.parametrize("nbx,nby", [(64, 32), (128, 128), (128, 256)])
def test_dense_and_fft_poisson_agree(nbx, nby, scipy_passes):
    """The dense matrices, scipy.fft's passes (the CPU's) and torch's real FFTs (the GPU's) solve alike."""
    dens = ElectroDensity((0.0, 0.0, 100.0, 50.0), nbx, nby, 1.0, np.zeros((0, 4)), torch.device("cpu"),
                          torch.float64)
    rho = torch.rand(nbx, nby, dtype=torch.float64)
    dens.dense = True
    a = dens.solve(rho, potential=True)
    dens.dense, dens.cpu = False, scipy_passes
    b = dens.solve(rho, potential=True)
    for u, v in zip(a, b, strict=True):
        assert torch.allclose(u, v, atol=1e-9)
