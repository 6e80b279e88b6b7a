"""The VJP fusion equals the explicit (d HPWL_net / d x)^T eps_net; the noise switches use it."""

from __future__ import annotations

import torch

from macrodiff.graph import build_graph, collate
from macrodiff.model import MacroDiffModel, ModelConfig, vjp_fusion
from macrodiff.physics import cell_positions, net_hpwl_wa


def test_vjp_equals_explicit_jacobian(other_design):
    g = build_graph(other_design)
    m = int(g["cell"].movable.sum())
    torch.manual_seed(0)
    x = (0.5 * torch.randn(m, 2)).double()
    eps_net = torch.randn(g["net"].num_nodes, dtype=torch.float64)
    jac = torch.autograd.functional.jacobian(lambda v: net_hpwl_wa(g, cell_positions(g, v)), x)  # [N, M, 2]
    explicit = torch.einsum("n,nmd->md", eps_net, jac)
    assert torch.allclose(vjp_fusion(g, x, eps_net), explicit, atol=1e-9)
    # differentiable in eps_net (training needs it): d/d eps_net of sum(result) = J summed
    e = eps_net.clone().requires_grad_(True)
    vjp_fusion(g, x, e).sum().backward()
    assert torch.allclose(e.grad, jac.sum((1, 2)), atol=1e-9)


def test_noise_net_is_pure_projection(other_design):
    cfg = ModelConfig(hidden=16, gnn_layers=2, base_width=8, attn_heads=2, noise="net")
    torch.manual_seed(1)
    model = MacroDiffModel(cfg).eval()
    torch.nn.init.normal_(model.net_head.weight, std=0.3)
    b = collate([build_graph(other_design)])
    x = torch.randn(int(b["cell"].movable.sum()), 2)
    captured = {}

    def hook(mod, inp, out) -> None:
        captured["eps_net"] = out.squeeze(1)

    model.net_head.register_forward_hook(hook)
    with torch.no_grad():
        eps = model(b, x, torch.tensor([3]))
    assert torch.allclose(eps, vjp_fusion(b, x, captured["eps_net"], cfg.gamma), atol=1e-5)
