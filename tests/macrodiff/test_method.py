"""The flow method: only macros move, macros land in the core; the shipped checkpoint loads and samples."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from flow.methods.registry import get_method
from macrodiff.method import DEFAULT_CKPT
from macrodiff.model import MacroDiffModel
from macrodiff.scheduler import DDIMScheduler
from macrodiff.train import FORMAT


def _tiny_ckpt(path, cfg):
    torch.manual_seed(0)
    model = MacroDiffModel(cfg)
    torch.save({"format": FORMAT, "config": {"model": cfg.to_dict(), "scheduler": DDIMScheduler().config.to_dict()},
                "model": model.state_dict(), "ema": None, "step": 0, "losses": []}, path)
    return path


def _check_moves_only_macros(design, res):
    p = res.placement
    mov = design.macro_mask & design.movable
    assert np.array_equal(p.x[~mov], design.placement.x[~mov])
    assert np.array_equal(p.y[~mov], design.placement.y[~mov])
    assert np.array_equal(p.orient, design.placement.orient)
    assert np.isfinite(p.x[mov]).all()
    xl, yl, xh, yh = design.core
    w, h = design.oriented_size(p.orient)
    assert (p.x[mov] >= xl - 1e-6).all() and (p.x[mov] + w[mov] <= xh + 1e-6).all()
    assert (p.y[mov] >= yl - 1e-6).all() and (p.y[mov] + h[mov] <= yh + 1e-6).all()
    assert not np.allclose(p.x[mov], design.placement.x[mov])


def test_method_moves_only_macros(small_design, tiny_config, tmp_path):
    ckpt = _tiny_ckpt(tmp_path / "tiny.pt", tiny_config)
    method = get_method("macrodiff")
    res = method.sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                        options={"ckpt": str(ckpt), "guidance_steps": 10, "steps": 4, "gif": True, "coords": None})
    _check_moves_only_macros(small_design, res)
    assert (tmp_path / "macrodiff_path.gif").exists()
    assert res.params["guidance_mode"] == "cells" and res.params["guidance"]["iterations_per_step"] == 10
    rows = res.info["candidates"]  # the model's warm start, then the hedge from the core centre
    assert [r["model"] for r in rows] == [True, False] and res.info["chosen"] in (0, 1)
    assert res.params["guidance"]["start"] == ("x0" if res.info["chosen"] == 0 else "centre")
    assert "coords" in res.info["ignored_options"] and res.info["cpu_seconds"] > 0
    again = method.sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                          options={"ckpt": str(ckpt), "guidance_steps": 10, "steps": 4})
    assert np.array_equal(again.placement.x, res.placement.x)  # seeded


def test_shipped_checkpoint(small_design, tmp_path):
    if not DEFAULT_CKPT.exists():
        pytest.skip("no shipped checkpoint")
    assert DEFAULT_CKPT.stat().st_size < 8 * 2**20
    res = get_method("macrodiff").sample(small_design, seed=1, device="cpu", work_dir=tmp_path,
                                         options={"guidance_steps": 10, "steps": 5})
    _check_moves_only_macros(small_design, res)
    assert res.info["ckpt_step"] > 0


def test_paper_and_guidance_only_methods(small_design, tiny_config, tmp_path):
    ckpt = _tiny_ckpt(tmp_path / "tiny.pt", tiny_config)
    paper = get_method("macrodiff-paper").sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                                                 options={"ckpt": str(ckpt), "guidance_steps": 5, "steps": 3})
    _check_moves_only_macros(small_design, paper)
    assert paper.params["guidance_mode"] == "full" and paper.params["guidance"]["steps"] == 5
    alone = get_method("guidance-only").sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                                               options={"steps": 3})
    _check_moves_only_macros(small_design, alone)
    assert alone.params["model"] is None and alone.params["ckpt"] is None and alone.info["model"] is False
    assert alone.params["guidance"]["anchor"] == 0.0  # no model: no sample to pull the macros toward
