"""Global placement's density-weight schedule: the mu rule's two forms, its floor, the stall stop."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flow.errors import FlowError
from flow.placer import PlacerParams, place
from flow.placer.global_place import RAMP_STILL, GlobalPlacer, density_weight_step
from flow.placer.mixed import PlateauStop
from tests.placer.tiny import tiny_design


def test_mu_rules():
    replace, dp = PlacerParams(), PlacerParams(mu_rule="dreamplace")
    for p in (replace, dp):  # HPWL fell: the weight grows
        assert density_weight_step(p, -10.0, 5) == pytest.approx(1.05 * 0.9999**5)
    assert density_weight_step(replace, 1e9, 5) == pytest.approx(0.95)  # RePlAce's form: floor 0.95
    assert density_weight_step(dp, 1e9, 5) == pytest.approx(1.05 * 0.95)  # DREAMPlace's: 1.05 x clamp
    assert density_weight_step(dp, 3.5e4, 5) > 1.0 > density_weight_step(replace, 3.5e4, 5)
    with pytest.raises(FlowError, match="mu_rule"):
        place(tiny_design(cells=60, macros=0, seed=1), seed=0, device="cpu", params=PlacerParams(mu_rule="x"))


def _placer(**kw) -> GlobalPlacer:
    d = tiny_design(cells=400, macros=2, pads=12, util=0.6, seed=8)
    p = d.placement.copy()
    return GlobalPlacer(d, p, d.cell_mask & d.movable, PlacerParams(**kw), seed=0, device=torch.device("cpu"))


def test_density_weight_never_falls_below_its_start():
    # a tiny ref_hpwl: every HPWL rise cuts the weight by 0.95, so the rule alone would sink it
    gp = _placer(max_iterations=300, ref_hpwl=1.0, density_ramp_ratio=0.0)  # the mu rule alone
    lam0, seen = gp.density_weight, []
    gp.run(300, on_step=lambda step: seen.append(gp.density_weight))
    assert min(seen) == lam0 and max(seen) > lam0
    assert any(a > lam0 and b == lam0 for a, b in zip(seen, seen[1:], strict=False))  # back to the floor


def test_stalled_global_placement_stops_with_its_least_overflow_iterate():
    # an unreachable stop overflow: the run ends by the stall rule, on the least-overflow iterate
    gp = _placer(stop_overflow=0.0, stall_iterations=25, max_iterations=2000)
    gp.run(2000)
    assert gp.iterations < 2000
    least, least_it = gp.least
    assert gp.iterations - least_it == 25
    assert least == min(ov for _, _, ov, _ in gp.history) == gp.best[0]
    res = gp.result()
    assert np.isfinite(res.x).all() and res.iterations == gp.iterations


def test_the_mixed_first_leg_stops_a_plateau_after_its_overflow_first_fell():
    d = tiny_design(cells=400, macros=2, pads=12, util=0.5, seed=6)
    d.terminal[d.macro_mask] = False  # macros movable: the mixed-size first leg
    d = d.with_placement(d.placement)
    movable = (d.cell_mask | d.macro_mask) & d.movable

    def first_leg(**kw) -> tuple[GlobalPlacer, PlateauStop]:
        params = PlacerParams(stop_overflow=0.0, **kw)  # nothing but the plateau ends it
        gp = GlobalPlacer(d, d.placement.copy(), movable, params, seed=0, device=torch.device("cpu"))
        stop = PlateauStop(params.mixed_plateau_overflow, params.mixed_plateau_iterations)
        gp.run(800, on_step=stop)
        return gp, stop

    gp, stop = first_leg(mixed_plateau_overflow=0.4, mixed_plateau_iterations=60)
    first = next(it for it, _, ov, _ in gp.history if ov < 0.4)
    assert stop.start == first and gp.iterations == first + 60
    assert stop.weight == gp.history[first - 1][3] < gp.density_weight  # the weight grew on from there
    whole, never = first_leg(mixed_plateau_overflow=0.0)
    assert never.start is None and never.weight is None and whole.iterations == 800


def _ramp_steps(rows) -> list[int]:
    return [i for i in range(1, len(rows) - 1) if rows[i + 1][3] / rows[i][3] == pytest.approx(1.2)]


def test_the_weight_ramps_while_nothing_spreads_until_the_density_pulls_its_share(ibm01):
    """ICCAD04 ibm01's cells and macros from the centre (the mixed-size first leg) sit in a clump that does
    not move: the weight grows by `density_ramp_step` on those iterations until the density's pull is
    `density_ramp_ratio` of the wirelength's, then by the mu rule; without the ramp it is far lower then."""
    movable = (ibm01.cell_mask | ibm01.macro_mask) & ibm01.movable

    def leg(ratio: float) -> GlobalPlacer:
        gp = GlobalPlacer(ibm01, ibm01.placement.copy(), movable, PlacerParams(density_ramp_ratio=ratio),
                          seed=0, device=torch.device("cpu"))
        gp.run(80)
        return gp

    ramped, plain = leg(0.3), leg(0.0)
    rows = ramped.history
    ramps = _ramp_steps(rows)
    assert len(ramps) >= 10 and ramped.pull >= 0.3 and not ramped.ramping
    assert all(abs(rows[i][2] - rows[i - 1][2]) < RAMP_STILL for i in ramps)  # only while nothing spreads
    assert max(rows[i + 1][3] / rows[i][3] for i in range(ramps[-1] + 1, len(rows) - 1)) <= 1.05 + 1e-9
    assert ramped.density_weight > 10 * plain.density_weight and not _ramp_steps(plain.history)


def test_the_weight_does_not_ramp_while_the_nodes_spread_or_when_given():
    """A design whose overflow falls from the first iteration ramps only on its still iterations; a leg
    given its weight does not ramp."""
    ramped = _placer(max_iterations=600, density_ramp_ratio=0.3)
    ramped.run(600)
    rows = ramped.history
    assert all(abs(rows[i][2] - rows[i - 1][2]) < RAMP_STILL for i in _ramp_steps(rows))
    assert ramped.overflow <= 0.1
    d = tiny_design(cells=400, macros=2, pads=12, util=0.6, seed=8)
    given = GlobalPlacer(d, d.placement.copy(), d.cell_mask & d.movable, PlacerParams(density_ramp_ratio=0.3),
                         seed=0, device=torch.device("cpu"), lam_init=rows[0][3])
    assert not given.ramping
