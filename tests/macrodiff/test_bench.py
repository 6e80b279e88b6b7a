"""`macrodiff bench` on a small generated design: every requested column, CSV + Markdown; a finished seed is not
run again (no file of it rewritten); its flow columns are the preset macrodiff-bench through the grid planner."""

from __future__ import annotations

from dataclasses import replace

import pandas as pd
import torch

from flow.generate import generate_design, write_generated
from macrodiff.bench import BenchConfig, plan_bench, run_bench, run_flow
from macrodiff.checkpoint import FORMAT
from macrodiff.model import MacroDiffModel
from macrodiff.scheduler import DDIMScheduler


def test_bench_columns_and_resume(tmp_path, tiny_config):
    d, ref = generate_design(cells=400, macros=6, pads=16, seed=7, name="mdbench")
    aux = write_generated(tmp_path / "design", d, ref)
    torch.manual_seed(0)
    ckpt = tmp_path / "tiny.pt"
    torch.save({"format": FORMAT, "config": {"model": tiny_config.to_dict(),
                                             "scheduler": DDIMScheduler().config.to_dict()},
                "model": MacroDiffModel(tiny_config).state_dict(), "ema": None, "step": 0, "losses": []}, ckpt)
    cfg = BenchConfig(designs=[str(aux)], seeds=1, runs=tmp_path / "runs", ckpt=str(ckpt), device="cpu",
                      columns=["unguided", "macro-guidance-only", "macrodiff", "guidance-only", "initial"])
    out = tmp_path / "bench.csv"
    summary = run_bench(cfg, out, log=lambda *_: None)
    assert set(summary.method) == {"unguided", "macro-guidance-only", "macrodiff", "guidance-only", "initial"}
    assert dict(zip(summary.method, summary.column, strict=True))["macrodiff"] == "b"
    flow_rows = summary[summary.method.isin(["macrodiff", "guidance-only", "initial"])]
    assert (flow_rows.final_hpwl > 0).all() and (summary.macro_hpwl > 0).all()
    assert float(summary[summary.method == "initial"].macro_vs_initial.iloc[0]) == 1.0
    assert out.with_suffix(".md").read_text().startswith("| design | column | method |")
    seeds = pd.read_csv(out.with_suffix(".seeds.csv"))
    assert len(seeds) == 5
    files = sorted(p for pat in ("*.manifest.json", "run.log", "metrics.json", "0?-*.pl")
                   for p in (tmp_path / "runs").rglob(pat))
    assert len([p for p in files if p.name == "run.log"]) == 3 and len([p for p in files if "manifest" in p.name]) == 15
    stamps = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files}
    said = []
    again = run_bench(cfg, out, log=said.append)  # finished seeds are not run again: not a stage, not a log line
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files} == stamps  # no manifest, run.log rewritten
    assert "0 flow seeds to run, 3 finished (1 jobs)" in said
    pd.testing.assert_series_equal(again.final_hpwl, summary.final_hpwl)
    pd.testing.assert_frame_equal(pd.read_csv(out.with_suffix(".seeds.csv")).drop(columns=["sample_wall_s",
                                  "sample_cpu_s"]), seeds.drop(columns=["sample_wall_s", "sample_cpu_s"]))


def test_bench_is_a_preset_of_the_planner(tmp_path, monkeypatch):
    """The bench's flow columns map onto MACRODIFF_BENCH: mixed = dreamplace-mixed with its own seed count,
    chipdiffusion = pl:<baselines>/chipdiffusion-iccad04/<design>.macros.pl (the flow's one baselines lookup),
    the checkpoint on the model columns only; a design without a ChipDiffusion file leaves that column out."""
    d, ref = generate_design(cells=200, macros=4, pads=8, seed=3, name="mdplan")
    aux = write_generated(tmp_path / "design", d, ref)
    bl = tmp_path / "baselines" / "chipdiffusion-iccad04"
    bl.mkdir(parents=True)
    (bl / "mdplan.macros.pl").write_text((aux.parent / "mdplan.ref.pl").read_text())
    monkeypatch.setenv("FLOW_BASELINES", str(bl.parent))
    ckpt = tmp_path / "c.pt"
    ckpt.write_bytes(b"")
    cfg = BenchConfig(designs=[str(aux)], seeds=2, mixed_seeds=3, runs=tmp_path / "runs", ckpt=str(ckpt),
                      device="cpu", columns=["unguided", "macrodiff", "guidance-only", "initial", "chipdiffusion",
                                             "mixed"])
    cells = plan_bench(cfg)
    got = {c.column: (c.method, c.cfg.seeds, c.cfg.ckpt) for c in cells}
    assert got == {"macrodiff": ("macrodiff", 2, str(ckpt)), "guidance-only": ("guidance-only", 2, str(ckpt)),
                   "initial": ("initial", 2, None), "chipdiffusion": (f"pl:{bl}/mdplan.macros.pl", 2, None),
                   "mixed": ("dreamplace-mixed", 3, None)}
    assert all(c.cfg.placer == "builtin" and not c.cfg.plots and c.cfg.out == tmp_path / "runs" for c in cells)
    (bl / "mdplan.macros.pl").unlink()
    said = []
    cells = run_flow(replace(cfg, columns=["chipdiffusion"]), log=said.append)
    assert [c.skip for c in cells] == [f"no placement file {bl}/mdplan.macros.pl"]
    assert said == [f"mdplan: column chipdiffusion left out (no placement file {bl}/mdplan.macros.pl)",
                    "0 flow seeds to run, 0 finished (1 jobs)"]


def test_the_congestion_column_runs_only_when_named(tmp_path):
    """macrodiff-congestion is macrodiff with congestion_rounds=3 in its own folder (macrodiff@congestion),
    left out of the default columns."""
    from macrodiff.bench import DEFAULT_COLUMNS

    assert "macrodiff-congestion" not in DEFAULT_COLUMNS and "macrodiff" in DEFAULT_COLUMNS
    d, ref = generate_design(cells=200, macros=4, pads=8, seed=3, name="mdcong")
    aux = write_generated(tmp_path / "design", d, ref)
    cfg = BenchConfig(designs=[str(aux)], seeds=1, runs=tmp_path / "runs", device="cpu",
                      columns=["macrodiff-congestion"])
    (cell,) = plan_bench(cfg)
    assert cell.method == "macrodiff@congestion" and cell.cfg.options == {"congestion_rounds": 3}
