"""The flow method: only macros move (and, with warm_cells, the std cells it spread), macros land in the core;
the shipped checkpoint loads and samples."""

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


def _check_moves_only_macros(design, res, cells: bool = False):
    """Only the movable macros moved (with ``cells``: and every movable std cell, inside the core, the
    density weight the flow's cell placement goes on from reported)."""
    p = res.placement
    mov = design.macro_mask & design.movable
    if cells:
        spread = design.cell_mask & design.movable
        xl, yl, xh, yh = design.core
        assert (p.x[spread] >= xl - 1e-6).all() and (p.x[spread] + design.width[spread] <= xh + 1e-6).all()
        assert not np.allclose(p.x[spread], design.placement.x[spread])
        assert res.info["warm_cells"]["density_weight"] > 0 and res.params["warm_cells"] is True
        mov = mov | spread
    else:
        assert "warm_cells" not in res.info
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
    _check_moves_only_macros(small_design, res, cells=True)
    assert (tmp_path / "macrodiff_path.gif").exists()
    assert res.params["guidance_mode"] == "cells" and res.params["guidance"]["iterations_per_step"] == 10
    rows = res.info["candidates"]  # the hedge from the core centre (the seed itself), then the model's start
    assert [r["model"] for r in rows] == [False, True] and res.info["chosen"] in (0, 1)
    assert res.params["guidance"]["start"] == ("centre" if res.info["chosen"] == 0 else "x0")
    alone = get_method("guidance-only").sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                                               options={"guidance_steps": 10, "steps": 4, "candidates": 1})
    assert alone.info["candidates"][0]["score"] == rows[0]["score"]  # the hedge is guidance-only's first
    assert "coords" in res.info["ignored_options"] and res.info["cpu_seconds"] > 0
    again = method.sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                          options={"ckpt": str(ckpt), "guidance_steps": 10, "steps": 4})
    assert np.array_equal(again.placement.x, res.placement.x)  # seeded
    cold = method.sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                         options={"ckpt": str(ckpt), "guidance_steps": 10, "steps": 4, "warm_cells": "false"})
    _check_moves_only_macros(small_design, cold)
    mov = small_design.macro_mask & small_design.movable
    assert np.array_equal(cold.placement.x[mov], res.placement.x[mov])  # the same macros either way


def test_warm_cells_option_is_checked(small_design, tmp_path):
    from macrodiff.errors import MacroDiffError

    with pytest.raises(MacroDiffError, match="warm_cells: expected true or false"):
        get_method("guidance-only").sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                                           options={"warm_cells": "maybe"})


def test_shipped_checkpoint(small_design, tmp_path):
    if not DEFAULT_CKPT.exists():
        pytest.skip("no shipped checkpoint")
    assert DEFAULT_CKPT.stat().st_size < 8 * 2**20
    res = get_method("macrodiff").sample(small_design, seed=1, device="cpu", work_dir=tmp_path,
                                         options={"guidance_steps": 10, "steps": 5})
    _check_moves_only_macros(small_design, res, cells=True)
    assert res.info["ckpt_step"] > 0


def test_paper_and_guidance_only_methods(small_design, tiny_config, tmp_path):
    ckpt = _tiny_ckpt(tmp_path / "tiny.pt", tiny_config)
    paper = get_method("macrodiff-paper").sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                                                 options={"ckpt": str(ckpt), "guidance_steps": 5, "steps": 3})
    _check_moves_only_macros(small_design, paper)
    assert paper.params["guidance_mode"] == "full" and paper.params["guidance"]["steps"] == 5
    alone = get_method("guidance-only").sample(small_design, seed=0, device="cpu", work_dir=tmp_path,
                                               options={"steps": 3})
    _check_moves_only_macros(small_design, alone, cells=True)
    assert alone.params["model"] is None and alone.params["ckpt"] is None and alone.info["model"] is False
    assert alone.params["guidance"]["anchor"] == 0.0  # no model: no sample to pull the macros toward


def test_flow_places_cells_on_from_the_sample(tmp_path):
    """`flow run --method guidance-only`: with the built-in placer the place stage's global placement goes on
    from the cells the sample spread (its request and metrics say so, the placer's log too) and the
    candidates are ranked by the `warm` proxy; `warm_cells=false`, or DREAMPlace (its stand-in here), which
    takes no warm start, place them from their own start, ranked by `place`. All legal."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    from flow.generate import generate_design, write_generated

    d, ref = generate_design(cells=1200, macros=6, pads=20, seed=4, name="warmgen")
    aux = write_generated(tmp_path / "gen", d, ref)
    standin = Path(__file__).resolve().parents[1] / "dreamplace_standin"
    runs = {"warm": (["--placer", "builtin"], {}),
            "cold": (["--placer", "builtin", "--method-option", "warm_cells=false"], {}),
            "dreamplace": (["--placer", "dreamplace"], {"DREAMPLACE_ROOT": str(standin)})}
    seen = {}
    for label, (extra, env) in runs.items():
        out = tmp_path / label
        r = subprocess.run([sys.executable, "-m", "flow.cli", "run", str(aux), "--method", "guidance-only",
                            "--device", "cpu", "--threads", "1", "--no-plots", "--out", str(out), *extra],
                           capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1", **env},
                           timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        seed = out / "warmgen" / "guidance-only" / "seed0"
        met = json.loads((seed / "metrics.json").read_text())
        assert met["legal"] is True
        request = json.loads((seed / "03-place.manifest.json").read_text())["params"]
        sample = json.loads((seed / "01-sample.json").read_text())
        log = seed / "place" / "placer.log"
        warm_log = log.exists() and "# cells start where the placement has them" in log.read_text()
        seen[label] = (met["place_info"]["cells_start"], request.get("cells_start"), warm_log,
                       "warm_cells" in met["method_info"], sample["method_params"]["proxy"])
    assert seen == {"warm": ("sample", "sample", True, True, "warm"),
                    "cold": ("placer's own", None, False, False, "place"),
                    "dreamplace": ("placer's own", None, False, False, "place")}
