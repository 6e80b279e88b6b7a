"""Physics guidance: guided sampling beats unguided on overlap and HPWL; scheduler round trip."""

from __future__ import annotations

import torch

from flow.metrics import macro_hpwl
from macrodiff.graph import build_graph
from macrodiff.guidance import GuidanceConfig, PhysicsGuidance, config_for
from macrodiff.model import MacroDiffModel
from macrodiff.physics import overlap_area
from macrodiff.sampler import MacroDiffPipeline, sample_design
from macrodiff.scheduler import DDIMScheduler


def _overlap(design, placement) -> float:
    g = build_graph(design, placement)
    return float(overlap_area(g, g["cell"].pos))


def test_guided_beats_unguided(small_design, tiny_config):
    torch.manual_seed(0)
    model = MacroDiffModel(tiny_config)
    sched = DDIMScheduler()
    unguided = MacroDiffPipeline(model, sched, PhysicsGuidance(GuidanceConfig(mode="none")))
    guided = MacroDiffPipeline(model, sched, PhysicsGuidance(GuidanceConfig(steps=40, lr=0.03)))
    for seed in (0,):
        pu, _, _ = sample_design(small_design, unguided, seed=seed, num_inference_steps=10)
        pg, out, _ = sample_design(small_design, guided, seed=seed, num_inference_steps=10)
        assert len(out.path) == 10
        assert _overlap(small_design, pg) < _overlap(small_design, pu)
        assert macro_hpwl(small_design, pg) < macro_hpwl(small_design, pu)


def test_overlap_mode_removes_overlap(small_design):
    g = build_graph(small_design)
    x0 = 0.05 * torch.randn(int(g["cell"].movable.sum()), 2, generator=torch.Generator().manual_seed(0))
    x, _ = PhysicsGuidance(GuidanceConfig(mode="overlap", steps=150, lr=0.02))(g, x0)
    pos = g["cell"].pos.clone()
    pos[g["cell"].movable] = x
    start = g["cell"].pos.clone()
    start[g["cell"].movable] = x0
    assert float(overlap_area(g, pos)) < 0.2 * float(overlap_area(g, start))
    assert x.abs().max() <= 1.0


def test_paper_hyperparameters():
    c = config_for("bigblue3")
    assert (c.steps, c.lr, c.threshold) == (700, 0.005, 0.1)
    d = config_for("ibm06", "overlap", steps=5)
    assert d.steps == 5 and d.mode == "overlap" and d.lr == GuidanceConfig().lr


def test_ddim_recovers_x0_with_true_noise():
    sched = DDIMScheduler()
    x0 = torch.rand(10, 2) * 2 - 1
    noise = torch.randn(10, 2)
    sched.set_timesteps(20)
    assert sched.timesteps.tolist()[:2] == [190, 180] and sched.timesteps[-1] == 0
    x = sched.add_noise(x0, noise, torch.tensor(190))
    for t in sched.timesteps.tolist():
        eps = sched.eps_from_x0(x, x0, t)
        x, pred = sched.step(eps, t, x)
        assert torch.allclose(pred, x0, atol=1e-5)
    assert torch.allclose(x, x0, atol=1e-5)
