"""The one MacroDiff+ pipeline: from_pretrained, sample (best of K by its proxy, every candidate's CPU
counted), and the model changes the result."""

from __future__ import annotations

import numpy as np
import pytest

from macrodiff.errors import MacroDiffError
from macrodiff.method import DEFAULT_CKPT, GuidanceOnlyMethod, MacroDiffMethod
from macrodiff.sampler import MacroDiffPipeline, candidate_seed

FAST = {"clusters": 32, "max_iterations": 60, "flat_max_iterations": 20}


def test_candidate_zero_is_the_seed_itself():
    assert candidate_seed(7, 0) == 7
    assert len({candidate_seed(7, k) for k in range(5)}) == 5


def test_the_proxy_placement_is_the_users_made_cheaper():
    """The place proxy keeps the user's placer settings, with no detailed placement, one legalization order,
    its higher start density weight and its later stop (never lower than the user's)."""
    from flow.placer.params import PlacerParams
    from macrodiff.sampler import PROXY_DENSITY_WEIGHT, PROXY_STOP_OVERFLOW, proxy_params

    p = proxy_params(PlacerParams(bins_x=128, bins_y=64))
    assert (p.bins_x, p.bins_y, p.detailed, p.lg_order) == (128, 64, False, "center")
    assert (p.density_weight, p.stop_overflow) == (PROXY_DENSITY_WEIGHT, PROXY_STOP_OVERFLOW)
    q = proxy_params(PlacerParams(density_weight=0.05, stop_overflow=0.3))
    assert (q.density_weight, q.stop_overflow) == (0.05, 0.3)
    assert proxy_params(None).stop_overflow == PROXY_STOP_OVERFLOW


def test_best_of_k_keeps_the_lowest_score_and_counts_every_candidate(small_design):
    pipe = MacroDiffPipeline.from_pretrained(DEFAULT_CKPT, "cpu")
    res = pipe.sample(small_design, seed=0, guidance_options=FAST, steps=4, candidates=3, record_path=False)
    rows = res.info["candidates"]
    assert [r["candidate"] for r in rows] == [0, 1, 2]
    scores = [r["score"] for r in rows]
    assert res.info["chosen"] == int(np.argmin(scores))
    assert res.info["cpu_seconds_all"] >= 0.9 * sum(r["cpu_s"] for r in rows)
    assert all(r["legalization"]["displacement_max"] >= 0 for r in rows)
    one = pipe.sample(small_design, seed=0, guidance_options=FAST, steps=4, candidates=1, record_path=False)
    assert rows[0]["score"] == pytest.approx(one.info["candidates"][0]["score"])  # candidate 0 = the plain seed


def test_the_model_changes_the_result(small_design):
    """macrodiff and guidance-only differ only by the model: their macros must differ. By default the model's
    arrangement is the collapsed start's (3 % of its offsets), which on this 12-macro design the spreading
    nearly forgets (as it forgets the model's own positions unpinned); with the macros pinned at the model's
    positions first (the former default: start_scale 1, anchor 1) they end far from the centre start's."""
    opts = {"guidance_steps": None, "candidates": 1}
    b = GuidanceOnlyMethod().sample(small_design, seed=0, device="cpu", work_dir=".", options=opts)
    m = small_design.macro_mask & small_design.movable
    for more, apart in (({}, 1e-3), ({"start_scale": 1.0, "anchor": 1.0}, 1.0)):
        a = MacroDiffMethod().sample(small_design, seed=0, device="cpu", work_dir=".", options={**opts, **more})
        assert a.info["model"] and not b.info["model"]
        assert np.abs(a.placement.x[m] - b.placement.x[m]).max() > apart


def test_bad_requests_are_refused(small_design):
    pipe = MacroDiffPipeline.from_pretrained(None, "cpu")
    assert pipe.model is None
    with pytest.raises(MacroDiffError, match="candidates"):
        pipe.sample(small_design, candidates=0)
    with pytest.raises(MacroDiffError, match="proxy"):
        pipe.sample(small_design, proxy="magic")


def test_the_warm_proxy_scores_each_candidate(small_design):
    """proxy warm: the candidate's own cells placed on around its legal macros; it needs the flat guidance."""
    from macrodiff.sampler import warm_proxy

    pipe = MacroDiffPipeline.from_pretrained(DEFAULT_CKPT, "cpu")
    res = pipe.sample(small_design, seed=0, guidance_options={"max_iterations": 80}, steps=4, candidates=2,
                      proxy="warm", record_path=False)
    rows = res.info["candidates"]
    assert all(r["score"] == r["warm_hpwl"] > 0 for r in rows)
    assert res.info["chosen"] == int(np.argmin([r["score"] for r in rows]))
    placed, _, _, guide = pipe.candidate(small_design, seed=0, guidance="cells", options=FAST, use_model=True,
                                         steps=4)
    with pytest.raises(MacroDiffError, match="flat cell guidance"):
        warm_proxy(small_design, placed, guide, 0, None, "cpu")


def test_successive_halving_screens_every_candidate_and_finishes_one(small_design):
    """screen_iterations: every candidate stops there and is scored; only the chosen one goes on to the
    guidance's max_iterations, and it comes back as the flow's macros."""
    pipe = MacroDiffPipeline.from_pretrained(DEFAULT_CKPT, "cpu")
    opts = {"max_iterations": 120, "anchor_iterations": 20}
    res = pipe.sample(small_design, seed=0, guidance_options=opts, steps=4, candidates=3, centre_candidates=1,
                      proxy="guide_hpwl", screen_iterations=40, record_path=False)
    rows = res.info["candidates"]
    assert all(r["iterations"] <= 40 and r["score"] == r["guide_hpwl"] for r in rows)
    chosen = rows[res.info["chosen"]]
    assert res.info["chosen"] == int(np.argmin([r["score"] for r in rows]))
    assert chosen["continued"]["iterations"] > 40 or chosen["continued"]["overflow"] <= 0.07
    assert res.params["screen_iterations"] == 40
    m = small_design.macro_mask & small_design.movable
    assert np.isfinite(res.placement.x[m]).all()
    with pytest.raises(MacroDiffError, match="screen_iterations"):
        pipe.sample(small_design, guidance_options=opts, screen_iterations=120)
    with pytest.raises(MacroDiffError, match="flat cell guidance"):
        pipe.sample(small_design, guidance_options={**opts, "clusters": 8}, screen_iterations=40)


def test_whole_number_options_are_checked(small_design):
    """A method option that must be a whole number and is not is an error naming it, not an internal one."""
    for key in ("candidates", "screen_iterations", "steps"):
        with pytest.raises(MacroDiffError, match=f"method option {key}: expected a whole number, got 'abc'"):
            MacroDiffMethod().sample(small_design, seed=0, device="cpu", work_dir=".", options={key: "abc"})
    pipe = MacroDiffPipeline.from_pretrained(DEFAULT_CKPT, "cpu")
    with pytest.raises(MacroDiffError, match="max_iterations: expected int"):
        pipe.sample(small_design, guidance_options={"max_iterations": "abc"}, screen_iterations=40)
