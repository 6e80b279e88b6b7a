"""The MacroDiff+ dual-branch denoiser (paper Sec. 3.2).

- Hetero GNN: GATv2 over (cell, to, net) / (net, rev_to, cell), pin offsets as edge features,
  4 heads averaged, mean aggregation, timestep embedding added before each layer, residual +
  LayerNorm + ELU. Net embeddings -> eps_net (one scalar per net).
- Transformer "U-Net" over the movable-macro sequence: widths base x (1, 2, 4, 8), residual MLP
  blocks with the time embedding at every level, self-attention + cross-attention to the macro
  sizes at the two middle levels, skip connections. -> eps_cell (2 per macro).
- Fusion: eps = l_cell eps_cell + l_net (d HPWL_net / d x)^T eps_net, the second term a
  vector-Jacobian product of the per-net smooth WA HPWL (``vjp_fusion``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
from torch import nn
from torch_geometric.data import HeteroData
from torch_geometric.nn import GATv2Conv, HeteroConv

from flow.config import StrictConfig
from macrodiff.errors import MacroDiffError
from macrodiff.graph import C2N, N2C, dense_movable, graph_index
from macrodiff.physics import DEFAULT_GAMMA, cell_positions, net_hpwl_exact, net_hpwl_wa

NOISE_MODES = ("full", "cell", "net")
BRANCH_MODES = ("full", "gnn", "transformer")


@dataclass
class ModelConfig(StrictConfig):
    what = "model config key"  # class attributes (no annotation): not fields
    error_type = MacroDiffError

    hidden: int = 32
    gnn_layers: int = 5
    heads: int = 4
    base_width: int = 32
    width_mults: list[int] = field(default_factory=lambda: [1, 2, 4, 8])
    attn_levels: list[int] = field(default_factory=lambda: [1, 2])
    attn_heads: int = 4
    noise: str = "full"
    branches: str = "full"
    lambda_cell: float = 1.0
    lambda_net: float = 1.0
    gamma: float = DEFAULT_GAMMA

    def __post_init__(self) -> None:
        if self.noise not in NOISE_MODES:
            raise MacroDiffError(f"noise must be one of {NOISE_MODES}, got {self.noise!r}")
        if self.branches not in BRANCH_MODES:
            raise MacroDiffError(f"branches must be one of {BRANCH_MODES}, got {self.branches!r}")
        if self.branches == "transformer" and self.noise != "cell":
            raise MacroDiffError("--branches transformer has no net branch: use --noise cell")
        if any(w * self.base_width % self.attn_heads for w in self.width_mults):
            raise MacroDiffError("every U-Net width must be divisible by attn_heads")


def timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding of integer steps [B] -> [B, dim]."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    args = t.float()[:, None] * freqs[None]
    return torch.cat([torch.sin(args), torch.cos(args)], dim=1)


def vjp_fusion(data: HeteroData, x: torch.Tensor, eps_net: torch.Tensor, gamma: float = DEFAULT_GAMMA
               ) -> torch.Tensor:
    """(d HPWL_net(x) / d x)^T eps_net for movable-macro centres x [M, 2] and eps_net [num_nets].

    Differentiable in ``eps_net`` (create_graph when it needs a gradient); x only sets the point.
    """
    with torch.enable_grad():
        xv = x.detach().requires_grad_(True)
        hp = net_hpwl_wa(data, cell_positions(data, xv), gamma)
        (g,) = torch.autograd.grad(hp, xv, grad_outputs=eps_net, create_graph=eps_net.requires_grad)
    return g


class ResMLP(nn.Module):
    def __init__(self, width: int, temb: int):
        super().__init__()
        self.norm = nn.LayerNorm(width)
        self.fc1 = nn.Linear(width, 2 * width)
        self.t = nn.Linear(temb, 2 * width)
        self.fc2 = nn.Linear(2 * width, width)

    def forward(self, h: torch.Tensor, temb: torch.Tensor) -> torch.Tensor:
        y = self.fc1(self.norm(h)) + self.t(temb)[:, None]
        return h + self.fc2(nn.functional.silu(y))


class AttnBlock(nn.Module):
    """Self-attention (time-conditioned), cross-attention to the macro sizes, FFN; pre-norm residuals."""

    def __init__(self, width: int, temb: int, heads: int):
        super().__init__()
        self.t = nn.Linear(temb, width)
        self.n1, self.n2, self.n3 = nn.LayerNorm(width), nn.LayerNorm(width), nn.LayerNorm(width)
        self.self_attn = nn.MultiheadAttention(width, heads, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(width, heads, batch_first=True)
        self.ctx = nn.Linear(width, width)
        self.ffn = nn.Sequential(nn.Linear(width, 2 * width), nn.GELU(), nn.Linear(2 * width, width))

    def forward(self, h: torch.Tensor, temb: torch.Tensor, ctx: torch.Tensor, pad: torch.Tensor) -> torch.Tensor:
        y = self.n1(h) + self.t(temb)[:, None]
        h = h + self.self_attn(y, y, y, key_padding_mask=pad, need_weights=False)[0]
        c = self.ctx(ctx)
        h = h + self.cross_attn(self.n2(h), c, c, key_padding_mask=pad, need_weights=False)[0]
        return h + self.ffn(self.n3(h))


class TransformerUNet(nn.Module):
    def __init__(self, cfg: ModelConfig, in_dim: int, temb: int):
        super().__init__()
        ws = [cfg.base_width * m for m in cfg.width_mults]
        self.ws = ws
        self.attn_levels = set(cfg.attn_levels)
        self.inp = nn.Linear(in_dim, ws[0])
        self.size_emb = nn.ModuleList([nn.Linear(2, w) for w in ws])
        self.down = nn.ModuleList([ResMLP(w, temb) for w in ws])
        self.down_attn = nn.ModuleDict({str(i): AttnBlock(ws[i], temb, cfg.attn_heads) for i in self.attn_levels})
        self.down_proj = nn.ModuleList([nn.Linear(ws[i], ws[i + 1]) for i in range(len(ws) - 1)])
        self.up_proj = nn.ModuleList([nn.Linear(ws[i + 1], ws[i]) for i in range(len(ws) - 1)])
        self.merge = nn.ModuleList([nn.Linear(2 * w, w) for w in ws[:-1]])
        self.up = nn.ModuleList([ResMLP(w, temb) for w in ws[:-1]])
        self.up_attn = nn.ModuleDict({str(i): AttnBlock(ws[i], temb, cfg.attn_heads) for i in self.attn_levels})
        self.out_norm = nn.LayerNorm(ws[0])
        self.out = nn.Linear(ws[0], 2)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, z: torch.Tensor, sizes: torch.Tensor, mask: torch.Tensor, temb: torch.Tensor) -> torch.Tensor:
        pad = ~mask
        keep = mask[..., None].to(z.dtype)
        h = self.inp(z)
        skips = []
        for i in range(len(self.ws)):
            h = self.down[i](h, temb) * keep
            if i in self.attn_levels:
                h = self.down_attn[str(i)](h, temb, self.size_emb[i](sizes), pad) * keep
            if i < len(self.ws) - 1:
                skips.append(h)
                h = self.down_proj[i](h)
        for i in range(len(self.ws) - 2, -1, -1):
            h = self.merge[i](torch.cat([self.up_proj[i](h), skips[i]], -1))
            h = self.up[i](h, temb) * keep
            if i in self.attn_levels:
                h = self.up_attn[str(i)](h, temb, self.size_emb[i](sizes), pad) * keep
        return self.out(self.out_norm(h))


class HeteroGNN(nn.Module):
    def __init__(self, cfg: ModelConfig, temb: int):
        super().__init__()
        hd = cfg.hidden
        self.convs = nn.ModuleList()
        self.tc = nn.ModuleList([nn.Linear(temb, hd) for _ in range(cfg.gnn_layers)])
        self.tn = nn.ModuleList([nn.Linear(temb, hd) for _ in range(cfg.gnn_layers)])
        self.nc = nn.ModuleList([nn.LayerNorm(hd) for _ in range(cfg.gnn_layers)])
        self.nn_ = nn.ModuleList([nn.LayerNorm(hd) for _ in range(cfg.gnn_layers)])
        for _ in range(cfg.gnn_layers):
            conv = {
                rel: GATv2Conv((hd, hd), hd, heads=cfg.heads, concat=False, edge_dim=2, add_self_loops=False,
                               aggr="mean")
                for rel in (C2N, N2C)
            }
            self.convs.append(HeteroConv(conv, aggr="sum"))

    def forward(self, hc, hn, temb_c, temb_n, edge_index, edge_attr):
        for i, conv in enumerate(self.convs):
            hc = hc + self.tc[i](temb_c)
            hn = hn + self.tn[i](temb_n)
            out = conv({"cell": hc, "net": hn}, edge_index, edge_attr_dict=edge_attr)
            hc = hc + nn.functional.elu(self.nc[i](out["cell"]))
            hn = hn + nn.functional.elu(self.nn_[i](out["net"]))
        return hc, hn


CELL_IN, NET_IN = 8, 3


class MacroDiffModel(nn.Module):
    """eps_theta(G_t, t): noise on the movable-macro centres, [M, 2] for a (batched) graph."""

    def __init__(self, config: ModelConfig | None = None):
        super().__init__()
        cfg = self.config = config or ModelConfig()
        temb = cfg.hidden
        self.temb = nn.Sequential(nn.Linear(64, temb), nn.SiLU(), nn.Linear(temb, temb))
        self.cell_in = nn.Sequential(nn.Linear(CELL_IN, cfg.hidden), nn.SiLU(), nn.Linear(cfg.hidden, cfg.hidden))
        self.use_gnn = cfg.branches in ("full", "gnn")
        self.use_tf = cfg.branches in ("full", "transformer")
        if self.use_gnn:
            self.net_in = nn.Sequential(nn.Linear(NET_IN, cfg.hidden), nn.SiLU(), nn.Linear(cfg.hidden, cfg.hidden))
            self.gnn = HeteroGNN(cfg, temb)
            self.net_head = nn.Linear(cfg.hidden, 1)
            nn.init.zeros_(self.net_head.weight)
            nn.init.zeros_(self.net_head.bias)
        if self.use_tf:
            self.unet = TransformerUNet(cfg, cfg.hidden, temb)
        else:
            self.cell_head = nn.Linear(cfg.hidden, 2)
            nn.init.zeros_(self.cell_head.weight)
            nn.init.zeros_(self.cell_head.bias)

    @classmethod
    def from_config(cls, d: dict) -> MacroDiffModel:
        return cls(ModelConfig.from_dict(d))

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def features(self, data: HeteroData, x_t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(cell features [Nc, 8], net features [Nn, 3], all cell centres) at the noisy state."""
        c, n = data["cell"], data["net"]
        pos = cell_positions(data, x_t)
        chip = data.chip[graph_index(data, "cell")]
        cf = torch.cat([4.0 * c.size, pos, c.is_macro[:, None].float(), c.movable[:, None].float(), chip], 1)
        hp = net_hpwl_exact(data, pos.detach())
        nf = torch.cat([2.0 * hp[:, None], torch.log1p(n.degree)], 1)
        return cf, nf, pos

    def forward(self, data: HeteroData, x_t: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        c = data["cell"]
        if x_t.shape != (int(c.movable.sum()), 2):
            raise MacroDiffError(f"x_t must be [num_movable_macros, 2], got {tuple(x_t.shape)}")
        t = t.reshape(-1)
        temb = self.temb(timestep_embedding(t, 64))
        cb = graph_index(data, "cell")
        cf, nf, _ = self.features(data, x_t)
        hc = self.cell_in(cf)
        eps = torch.zeros_like(x_t)
        if self.use_gnn:
            nb = graph_index(data, "net")
            ei = {C2N: data[C2N].edge_index, N2C: data[N2C].edge_index}
            ea = {C2N: 10.0 * data[C2N].edge_attr, N2C: 10.0 * data[N2C].edge_attr}
            hc, hn = self.gnn(hc, self.net_in(nf), temb[cb], temb[nb], ei, ea)
            if cfg.noise in ("full", "net"):
                eps_net = self.net_head(hn).squeeze(1)
                eps = eps + cfg.lambda_net * vjp_fusion(data, x_t, eps_net, cfg.gamma)
        if cfg.noise in ("full", "cell"):
            if self.use_tf:
                z, mask = dense_movable(data, hc[c.movable])
                sizes, _ = dense_movable(data, 4.0 * c.size[c.movable])
                out = self.unet(z, sizes, mask, temb)
                eps_cell = out[mask]
            else:
                eps_cell = self.cell_head(hc[c.movable])
            eps = eps + cfg.lambda_cell * eps_cell
        return eps
