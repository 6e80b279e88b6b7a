"""Cell-aware (``cells``) and scale-free macro-level (``macro``) guidance, from random and inside sampling."""

from __future__ import annotations

import pytest
import torch

from flow.metrics import macro_hpwl
from macrodiff.errors import MacroDiffError
from macrodiff.graph import build_graph, placement_from_positions
from macrodiff.guidance import make_guidance
from macrodiff.model import MacroDiffModel
from macrodiff.physics import overlap_area
from macrodiff.sampler import MacroDiffPipeline, guide_from_random, sample_design
from macrodiff.scheduler import DDIMScheduler


def _stopped(gp) -> bool:
    """The flat leg ended by the placer's stop rule (spread to the density target) or 200 iterations into
    its plateau (the flow's mixed-size first leg's stop, the guidance's default)."""
    start = next(it for it, _, ov, _ in gp.history if ov < gp.params.mixed_plateau_overflow)
    return gp.overflow <= gp.params.stop_overflow or gp.iterations == start + 200


def _random_start(design, seed=0):
    g = build_graph(design)
    m = int(g["cell"].movable.sum())
    x = torch.rand((m, 2), generator=torch.Generator().manual_seed(seed)) * 2 - 1
    return g, placement_from_positions(design, g, x.clamp(-0.9, 0.9))


def test_cells_guidance_from_random_spreads_and_shortens(small_design):
    d = small_design
    g, start = _random_start(d)
    guide = make_guidance(d, g, "cells", seed=0)
    out = guide_from_random(g, guide, num_steps=5, generator=torch.Generator().manual_seed(0))
    placed = placement_from_positions(d, g, out.positions)
    assert out.positions.abs().max() <= 1.0
    assert macro_hpwl(d, placed) < macro_hpwl(d, start)
    assert _stopped(guide.placer)
    assert len(out.path) == 5


def test_cells_guidance_legs_at_every_step(small_design, tiny_config):
    """The former scheme: a placer leg at every DDIM step, macros reset to x0-hat before each."""
    torch.manual_seed(0)
    pipe = MacroDiffPipeline(MacroDiffModel(tiny_config), DDIMScheduler())
    guides = []

    def factory(graph):
        guides.append(make_guidance(small_design, graph, "cells", seed=0, iterations_per_step=5, start="x0"))
        return guides[-1]

    placed, out, g = sample_design(small_design, pipe, seed=0, num_inference_steps=6, guidance_factory=factory)
    gp = guides[0].placer
    assert gp.iterations > 5 * 5  # five legs of 5, then the last leg until the stop rule
    assert _stopped(gp)
    assert len(out.path) == 6
    assert "setup_s" in out.times


def test_macro_guidance_from_random_beats_the_pl_on_ibm01(ibm01):
    """The scale-free macro-level guidance alone, from uniform random centres, reaches a lower
    macro-level HPWL than the design's own .pl, with (almost) no macro overlap."""
    g = build_graph(ibm01)
    guide = make_guidance(ibm01, g, "macro", steps=50)
    out = guide_from_random(g, guide, num_steps=20, generator=torch.Generator().manual_seed(0), record_path=False)
    placed = placement_from_positions(ibm01, g, out.positions)
    assert macro_hpwl(ibm01, placed) < macro_hpwl(ibm01)
    pos = g["cell"].pos.clone()
    pos[g["cell"].movable] = out.positions
    assert float(overlap_area(g, pos)) / 4.0 < 1e-3  # < 0.1% of the core


def test_paper_mode_ignores_the_macro_schedules(small_design):
    g = build_graph(small_design)
    a = make_guidance(small_design, g, "full", steps=10)
    x0 = g["cell"].pos[g["cell"].movable].clone()
    x1, _ = a(g, x0, step=0, num_steps=20)
    x2, _ = a(g, x0, step=19, num_steps=20)
    assert torch.equal(x1, x2)  # the paper's loop has no schedule over the run


def test_cells_guidance_flat_netlist_places_every_cell_with_the_macros(small_design):
    """clusters=-1: no clusters, the placer works on the design itself (every std cell movable)."""
    d = small_design
    g, start = _random_start(d)
    guide = make_guidance(d, g, "cells", seed=0, clusters=-1)
    assert guide.clustered is None
    assert guide.placer.n_mov == int((d.cell_mask & d.movable).sum() + g["cell"].movable.sum())
    out = guide_from_random(g, guide, num_steps=4, generator=torch.Generator().manual_seed(0))
    assert macro_hpwl(d, placement_from_positions(d, g, out.positions)) < macro_hpwl(d, start)
    assert _stopped(guide.placer)


def test_model_weight_power_blends_x0_hat_with_the_placers_macros(small_design):
    d = small_design
    g = build_graph(d)
    guide = make_guidance(d, g, "cells", seed=0, model_weight_power=2.0, start_scale=1.0)
    x0 = torch.full((int(g["cell"].movable.sum()), 2), 0.5)
    tx, _ = guide.target(x0, step=0, num_steps=4)  # weight (1/4)^2 on x0-hat, the rest where the placer
    # has the macros: collapsed at the core centre before the first leg
    xl, _, w, _ = guide.scale
    want = xl + 0.75 * w  # x0-hat 0.5 in normalized units
    centre = xl + 0.5 * w
    assert abs(float(tx.mean()) - (centre + (want - centre) / 16)) < 0.02 * w
    last, _ = guide.target(x0, step=3, num_steps=4)  # weight 1: x0-hat itself
    assert abs(float(last.mean()) - want) < 1e-6 * w


def test_default_cells_guidance_runs_once_and_pulls_toward_the_sample(small_design):
    """Default: the steps before the last hand x0-hat on untouched; the last runs the placer once; with
    the macros started at the sample and pulled toward it early on, a stronger pull ends nearer it."""
    d = small_design
    g = build_graph(d)
    x0 = torch.rand((int(g["cell"].movable.sum()), 2), generator=torch.Generator().manual_seed(3)) * 1.6 - 0.8
    free = make_guidance(d, g, "cells", seed=0, anchor=0.0)
    same, info = free(g, x0, step=0, num_steps=3)
    assert torch.equal(same, x0) and info["steps"] == 0 and free.placer.iterations == 0
    dist = {}
    for anchor in (0.0, 0.5):
        guide = make_guidance(d, g, "cells", seed=0, anchor=anchor, anchor_iterations=10_000, start_scale=1.0)
        out, info = guide(g, x0, step=2, num_steps=3)
        assert info["steps"] > 0 and out.abs().max() <= 1.0
        dist[anchor] = float((out - x0).norm(dim=1).mean())
    assert dist[0.5] < 0.5 * dist[0.0]


def test_cells_guidance_stops_into_its_plateau_as_the_mixed_first_leg(small_design):
    """``plateau_iterations`` N: the flat leg stops N iterations after its overflow first fell under the
    placer's ``mixed_plateau_overflow`` (an unreachable stop overflow: nothing else ends it)."""
    from flow.placer.params import PlacerParams

    d = small_design
    g = build_graph(d)
    x0 = torch.rand((int(g["cell"].movable.sum()), 2), generator=torch.Generator().manual_seed(3)) * 1.6 - 0.8
    params = PlacerParams(stop_overflow=0.0)
    legs = {}
    for n in (0, 40):
        guide = make_guidance(d, g, "cells", seed=0, plateau_iterations=n, placer_params=params)
        guide(g, x0, step=0, num_steps=1)
        legs[n] = guide.placer
    whole, stopped = legs[0], legs[40]
    start = next(it for it, _, ov, _ in whole.history if ov < params.mixed_plateau_overflow)
    assert whole.iterations == 1000 and stopped.iterations == start + 40
    assert stopped.history == whole.history[: start + 40]  # the same leg, cut


def test_cells_guidance_start_must_be_known(small_design):
    with pytest.raises(MacroDiffError, match="start must be"):
        make_guidance(small_design, build_graph(small_design), "cells", start="random")


def test_edge_pull_brings_big_macros_to_the_core_edge(small_design):
    """edge_pull moves the big macros (here: the largest only) toward their nearest core edge."""
    d = small_design
    g = build_graph(d)
    m = g["cell"].node[g["cell"].movable].numpy()
    xl, yl, xh, yh = d.core
    area = d.width[m] * d.height[m] / ((xh - xl) * (yh - yl))
    big = m[area.argmax()]
    x0 = torch.zeros((len(m), 2))
    gap = {}
    for pull in (0.0, 0.3):
        guide = make_guidance(d, g, "cells", seed=0, anchor=0.0, edge_pull=pull, edge_macro_area=0.999 * area.max(),
                              flat_finish=False, plateau_iterations=0)  # the pull over the whole leg
        p = placement_from_positions(d, g, guide(g, x0, step=0, num_steps=1)[0])
        w, h = d.oriented_size(p.orient)
        gap[pull] = min(p.x[big] - xl, p.y[big] - yl, xh - p.x[big] - w[big], yh - p.y[big] - h[big])
    assert gap[0.0] > 0.1 * (xh - xl)  # without the pull it sits well inside the core
    assert gap[0.3] < 0.2 * gap[0.0]


def test_cells_guidance_inflates_the_congested_cells(small_design):
    """The routability option: inflation rounds in the last leg, each at the overflow trigger, each
    granted at most its budget; the macros still come back inside the core at the stop rule."""
    d = small_design
    g, start = _random_start(d)
    guide = make_guidance(d, g, "cells", seed=0, congestion_rounds=2, congestion_overflow=0.6, congestion_budget=0.05)
    spare = guide.placer.spare_area
    out = guide_from_random(g, guide, num_steps=2, generator=torch.Generator().manual_seed(0))
    rounds = guide.summary["inflation"]
    assert 1 <= len(rounds) <= 2
    assert rounds[0]["granted"] > 0  # the clump at overflow 0.6 is congested
    cells_area = float((d.width * d.height)[d.cell_mask & d.movable].sum())
    assert rounds[0]["granted"] * cells_area <= 0.05 * spare * (1 + 1e-9)
    assert out.positions.abs().max() <= 1.0
    assert _stopped(guide.placer)


def test_cells_guidance_without_congestion_places_as_without_the_option(small_design):
    """Where no g-cell is congested (a million tracks), the one check asks for nothing and the leg goes
    on undisturbed: the same macros as without the option, bit for bit."""
    d = small_design
    outs = []
    # the check at overflow 0.4: before the leg's plateau stop (it stops near 0.33 on this design)
    for extra in ({}, {"congestion_rounds": 3, "congestion_tracks": 1e6, "congestion_overflow": 0.4}):
        g, _ = _random_start(d)
        guide = make_guidance(d, g, "cells", seed=0, **extra)
        outs.append((guide_from_random(g, guide, num_steps=2, generator=torch.Generator().manual_seed(0)), guide))
    assert torch.equal(outs[0][0].positions, outs[1][0].positions)
    checks = outs[1][1].summary["inflation"]
    assert len(checks) == 1 and checks[0]["wanted"] == 0.0 and checks[0]["granted"] == 0.0


@pytest.mark.parametrize(("key", "value", "match"), [
    ("congestion_rounds", "abc", "congestion_rounds: expected int, got 'abc'"),
    ("anchor", "abc", "anchor: expected float, got 'abc'"),
    ("congestion_overflow", 1.5, "0 < congestion_overflow < 1"),
    ("plateau_iterations", -1, "plateau_iterations >= 0"),
    ("start_scale", 0.0, "0 < start_scale <= 1"),
])
def test_a_bad_cell_guidance_option_is_named(small_design, key, value, match):
    """A method option of the wrong type or range (`--method-option KEY=VALUE`) is a clear error naming
    the key, not an internal error in the middle of sampling."""
    g, _ = _random_start(small_design)
    with pytest.raises(MacroDiffError, match=match):
        make_guidance(small_design, g, "cells", seed=0, **{key: value})


def test_start_scale_starts_the_macros_nearer_the_core_centre(small_design):
    """start_scale: the macros start (and stay pinned) at the core centre plus that fraction of the model's
    offsets from it; 1 is where the model put them."""
    g, _ = _random_start(small_design)
    m = int(g["cell"].movable.sum())
    x0 = (torch.rand((m, 2), generator=torch.Generator().manual_seed(3)) * 1.6 - 0.8)
    for scale in (1.0, 0.25):
        guide = make_guidance(small_design, g, "cells", seed=0, max_iterations=1, plateau_iterations=0,
                              anchor=1.0, anchor_iterations=1000, start_scale=scale)
        out, _ = guide(g, x0, step=0, num_steps=1)
        assert torch.allclose(out, scale * x0, atol=0.02), scale
