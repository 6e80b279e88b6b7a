"""`macrodiff bench` on a small generated design: every requested column, CSV + Markdown, resumable."""

from __future__ import annotations

import pandas as pd
import torch

from flow.generate import generate_design, write_generated
from macrodiff.bench import BenchConfig, run_bench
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
    manifests = sorted((tmp_path / "runs").rglob("*.manifest.json"))
    stamps = {p: (p.stat().st_mtime_ns, p.read_text()) for p in manifests}
    again = run_bench(cfg, out, log=lambda *_: None)  # finished seeds are not run again
    pd.testing.assert_series_equal(again.final_hpwl, summary.final_hpwl)
    assert manifests and {p: (p.stat().st_mtime_ns, p.read_text()) for p in manifests} == stamps  # none rewritten
    logs = "".join(p.read_text() for p in (tmp_path / "runs").rglob("run.log"))
    assert "skipped" in logs or "up to date" in logs
