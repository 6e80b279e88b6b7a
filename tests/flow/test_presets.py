"""`flow paper NAME` / `flow table --preset NAME`: every preset resolves; table1 and ablation-guidance run end to
end on a generated design (named bigblue3 so that the paper's figures sit beside ours); a missing checkpoint
fails with the train commands, and --train trains it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from click.testing import CliRunner

from flow.bookshelf import read_design, read_placement
from flow.cli import cli
from flow.errors import FlowError
from flow.generate import generate_design, write_generated
from flow.methods.registry import get_method
from flow.presets import CHECKPOINTS, PRESETS, get_preset
from flow.presets.checkpoints import CheckpointState, plan_commands, read_state
from flow.presets.paper import paper_figures
from flow.presets.plan import PresetChoice, plan_cells
from flow.presets.run import Training, run_preset
from flow.stages.placers import register_placer
from flow.stages.runner import RunConfig, seed_dir
from macrodiff.model import ModelConfig

FAST = {"steps": 2, "guidance_steps": 2}  # DDIM and guidance steps: seconds on the generated design
# the built-in placer cut short: machinery, not quality (gp_fail_overflow 1 keeps an unconverged seed)
BUILTIN_FAST = {"max_iterations": 30, "min_iterations": 10, "detailed": False, "gp_fail_overflow": 1.0}


@pytest.fixture(scope="module")
def bb3(tmp_path_factory) -> Path:
    """A small generated design called bigblue3 (the ablations' design), and a placer that puts its cells at
    the generator's reference."""
    d, ref = generate_design(cells=1200, macros=8, pads=24, seed=5, name="bigblue3")
    aux = write_generated(tmp_path_factory.mktemp("bb3"), d, ref)
    design = read_design(aux)
    refp = read_placement(aux.parent / "bigblue3.ref.pl", design)

    def place(design, placement, *, mixed, seed, device, work_dir, placer_params, timeout):
        out = placement.copy()
        c = design.cell_mask
        out.x[c], out.y[c] = refp.x[c], refp.y[c]
        return out, {"rule": "cells at the reference"}, {}

    register_placer("trivial-bb3", place)
    return aux


def _base(tmp_path: Path) -> RunConfig:
    return RunConfig(method="initial", placer="trivial-bb3", device="cpu", out=tmp_path / "runs", plots=False)


@pytest.mark.parametrize("name", list(PRESETS))
def test_preset_definition_resolves(name, tmp_path):
    p = get_preset(name)
    figures = paper_figures(p.paper_source)
    assert len(set(p.columns())) == len(p.columns()) and set(p.designs) <= set(figures["design"])
    assert set(p.metrics) <= set(figures["metric"])
    for v in p.variants:
        if v.paper:
            assert v.paper in set(figures["paper"]), v.paper
        if v.checkpoint:
            spec = CHECKPOINTS[v.checkpoint]
            ModelConfig(noise=spec.noise, branches=spec.branches)  # switches the model accepts
    assert sum(v.reference for v in p.variants) <= 1
    base = RunConfig(method="initial", placer="builtin", device="cpu", out=tmp_path / "runs", plots=False)
    choice = PresetChoice(p.columns(), 2, baselines=str(tmp_path / "none"), checkpoints=tmp_path / "ck")
    cells = plan_cells(p, [(d, d) for d in p.designs], base, choice)
    for d in p.designs:
        ran = [c for c in cells if c.design == d and c.cfg]
        assert len({c.method for c in ran}) == len(ran)  # no two columns share a runs folder
        for c in ran:
            get_method(c.method)
            v = p.variant(c.column)
            assert c.cfg.seeds == min(2, v.seeds or 2)
            if v.checkpoint:
                assert c.cfg.ckpt == str((tmp_path / "ck" / f"{v.checkpoint}.pt").resolve())
        skipped = {c.column: c.skip for c in cells if c.design == d and not c.cfg}
        if "ChipDiffusion" in p.columns() and p.variant("ChipDiffusion").method:
            assert skipped["ChipDiffusion"] == f"no placement file {tmp_path}/none/chipdiffusion-iccad04/{d}.macros.pl"


def test_ablation_guidance_end_to_end(bb3, tmp_path):
    p = get_preset("ablation-guidance")
    choice = PresetChoice(p.columns(), 1, FAST, checkpoints=tmp_path / "ck")
    out = tmp_path / "t" / "table.csv"
    res = run_preset(p, [("bigblue3", str(bb3))], _base(tmp_path), choice, out, Training(), progress=False)
    assert sorted(r.method for r in res.ran) == ["macrodiff-paper", "macrodiff-paper@cells",
                                                 "macrodiff-paper@none", "macrodiff-paper@overlap"]
    assert all(r.status == "ok" for r in res.ran)
    for r in res.ran:
        mode = json.loads((r.folder / "01-sample.json").read_text())["method_params"]["guidance_mode"]
        assert mode == {"macrodiff-paper": "full"}.get(r.method, r.method.split("@")[-1])
    s, by_method = res.summary.set_index("column"), res.summary.set_index("method")
    for r in res.ran:
        m = json.loads((r.folder / "metrics.json").read_text())
        row = by_method.loc[r.method]
        assert np.isclose(row["displacement_mean"], m["macro_displacement_total"])
        assert np.isclose(row["hpwl_mean"], m["hpwl"])
        assert np.isclose(row["hpwl_to_paper_best"], m["hpwl"] / 299.3e6)  # the best of the paper's Table 3
    ref = s.loc["MacroDiff+ (HPWL + overlap)"]
    assert ref["degr_hpwl_pct"] == 0 and ref["paper_hpwl_mean"] == 299.3e6 and ref["paper_displacement_mean"] == 8700
    over = s.loc["overlap guidance only"]
    assert over["paper_displacement_degr_pct"] == 114.0
    assert np.isclose(over["degr_displacement_pct"],
                      100 * (over["displacement_mean"] / ref["displacement_mean"] - 1))
    assert np.isnan(s.loc["cell-aware guidance"]["paper_hpwl_mean"])  # not in the paper
    md = res.paths["md"].read_text()
    assert "| bigblue3 | no guidance | 1 |" in md and "305.70 ± 8.00" in md and "108.10" in md and "+1147.4" in md
    assert r"\begin{tabular}" in res.paths["tex"].read_text()
    seeds = pd.read_csv(res.paths["seeds"])
    import numba

    from flow.placer.threads import resolve_threads

    threads = min(resolve_threads(0), numba.config.NUMBA_NUM_THREADS)  # --threads 0: every core, in-process
    for r in seeds.itertuples():
        assert Path(r.folder) == seed_dir(tmp_path / "runs", r.design, r.method, r.seed)
        assert r.cpu_sample >= 0 and r.load1_sample >= 0 and r.threads_sample == threads
    resolved = json.loads(res.paths["json"].read_text())
    assert resolved["runs"] == str((tmp_path / "runs").resolve()) and len(resolved["cells"]) == 4
    again = run_preset(p, [("bigblue3", str(bb3))], _base(tmp_path), choice, out, Training(), progress=False)
    assert again.ran == [] and again.summary["hpwl_mean"].equals(res.summary["hpwl_mean"])
    # the report of the preset folder finds its runs through table.json and carries the preset's own table
    from flow.report.build import build_report

    rep = build_report(out.parent, tmp_path / "report.html")
    html = rep.path.read_text()
    assert rep.seeds == 4 and "Preset ablation-guidance" in html and "+1147.4" in html


def test_table1_end_to_end(bb3, tmp_path):
    p = get_preset("table1")
    bl = tmp_path / "baselines" / "chipdiffusion-iccad04"
    bl.mkdir(parents=True)
    shutil.copy(bb3.parent / "bigblue3.ref.pl", bl / "bigblue3.macros.pl")
    choice = PresetChoice(["MacroDiff+", "ChipDiffusion", "MaskPlace"], 1, FAST, baselines=str(bl.parent))
    res = run_preset(p, [("bigblue3", str(bb3))], _base(tmp_path), choice, tmp_path / "t" / "table.csv",
                     Training(), progress=False)
    assert {r.method for r in res.ran} == {"macrodiff-paper", f"pl:{bl}/bigblue3.macros.pl"}
    assert all(r.status == "ok" for r in res.ran)
    s = res.summary[res.summary["design"] == "bigblue3"].set_index("column")
    assert s.loc["MaskPlace", "n"] == 0 and s.loc["MaskPlace", "paper_hpwl_mean"] == 325.7e6
    assert np.isclose(s.loc["MacroDiff+", "hpwl_to_paper_best"], s.loc["MacroDiff+", "hpwl_mean"] / 273.8e6)
    assert np.isclose(s.loc["ChipDiffusion", "paper_hpwl_to_paper_best"], 319.6 / 273.8)
    adaptec1 = res.summary[res.summary["design"] == "adaptec1"].set_index("column")
    assert adaptec1.loc["MacroDiff+", "paper_hpwl_mean"] == 69.1e6 and adaptec1.loc["MacroDiff+", "n"] == 0
    md = res.paths["md"].read_text()
    assert "| bigblue3 | MaskPlace | 0 | not run | 325.70 ± 13.70 (307.10) | - | - | 1.190 |" in md
    assert "| adaptec1 | MacroDiff+ | 0 | not run | 69.10 ± 1.00 (68.10) | - | - | 1.068 |" in md
    ours = res.summary.set_index(["design", "column"]).loc[("bigblue3", "MacroDiff+")]
    assert f"| bigblue3 | MacroDiff+ | 1 | {ours.hpwl_mean / 1e6:.3g} ({ours.hpwl_best / 1e6:.3g})" in md


def _ckpt(path: Path, noise: str, branches: str, step: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"config": {"model": {"noise": noise, "branches": branches}}, "step": step}, path)


def test_ablation_noise_without_checkpoints_lists_train_commands(bb3, tmp_path):
    runs = tmp_path / "runs"
    for args in (["paper", "ablation-noise"], ["table", "--preset", "ablation-noise"]):
        r = CliRunner().invoke(cli, [*args, "--designs", str(bb3), "--seeds", "1", "--runs", str(runs)])
        assert isinstance(r.exception, FlowError), r.output
        msg = str(r.exception)
        assert f"macrodiff dataset build --designs synthetic --variants 64 --out {runs}/data/synth" in msg
        for name, noise in (("full", "full"), ("noise-cell", "cell"), ("noise-net", "net")):
            assert (f"macrodiff train --data {runs}/data/synth --out {runs}/checkpoints/{name}.pt --steps 200 "
                    f"--noise {noise} --branches full") in msg
    assert not (runs / "bigblue3").exists()  # nothing ran
    _ckpt(runs / "checkpoints" / "noise-cell.pt", "full", "full", 5)
    with pytest.raises(FlowError, match="trained with --noise full --branches full"):
        read_state(runs / "checkpoints", CHECKPOINTS["noise-cell"])
    _ckpt(runs / "checkpoints" / "full.pt", "full", "full", 5)
    state = read_state(runs / "checkpoints", CHECKPOINTS["full"])
    assert state.step == 5
    data = [tmp_path]  # exists: no dataset command
    assert plan_commands([state], data, 20, None, retrain=False) == []
    assert plan_commands([state], data, 20, None, retrain=True)[0][-6:] == ["--steps", "20", "--noise", "full",
                                                                            "--branches", "full"]
    missing = CheckpointState(CHECKPOINTS["noise-net"], tmp_path / "x.pt", None)
    assert len(plan_commands([state, missing], data, 5, "cpu", retrain=True)) == 1


def test_train_flag_trains_the_missing_checkpoint(bb3, tmp_path):
    r = CliRunner().invoke(cli, ["paper", "ablation-noise", "--list"])
    assert r.exit_code == 0 and "macrodiff-paper@ckpt-noise-net checkpoint noise-net.pt" in r.output
    from macrodiff.cli import main as macrodiff_main

    data = tmp_path / "data"

    built = CliRunner().invoke(macrodiff_main, ["dataset", "build", "--designs", str(bb3), "--variants", "1",
                                                "--out", str(data), "--reference", "pl"])
    assert built.exit_code == 0, built.output
    p = get_preset("ablation-noise")
    choice = PresetChoice(["w/o eps_cell"], 1, FAST, checkpoints=tmp_path / "ck")
    res = run_preset(p, [("bigblue3", str(bb3))], _base(tmp_path), choice, tmp_path / "t" / "table.csv",
                     Training(True, 1, [data]), progress=False, echo=lambda s: None)
    assert [(s.spec.name, s.step) for s in res.checkpoints] == [("noise-net", 1)]
    assert [r.status for r in res.ran] == ["ok"]
    assert res.summary.set_index("column").loc["w/o eps_cell", "ckpt_step"] == 1
    assert "noise-net.pt (step 1)" in res.paths["md"].read_text()


def test_paper_congestion_column(bb3, tmp_path):
    """`flow paper table1 --metrics hpwl,congestion` (a real run: the built-in placer, 2 seeds): the top-10 % ACE
    column is flow table's (summarize's ace_10 mean and sample std, its cell text), HPWL alone by default."""
    from flow.tables import congestion_cell, table_of_runs

    bl = tmp_path / "baselines" / "chipdiffusion-iccad04"
    bl.mkdir(parents=True)
    shutil.copy(bb3.parent / "bigblue3.ref.pl", bl / "bigblue3.macros.pl")
    runs, out = tmp_path / "runs", tmp_path / "t"

    def args(table: Path) -> list[str]:
        return ["paper", "table1", "--designs", str(bb3), "--columns", "MacroDiff+,ChipDiffusion", "--seeds", "2",
                "--runs", str(runs), "--out", str(table), "--baselines", str(bl.parent), "--placer", "builtin",
                "--placer-params", json.dumps(BUILTIN_FAST), "--device", "cpu", "--no-plots", "--no-progress",
                "--method-option", "steps=2", "--method-option", "guidance_steps=2"]

    r = CliRunner().invoke(cli, [*args(out), "--metrics", "hpwl,congestion"])
    assert r.exit_code == 0, r.output
    summary = pd.read_csv(out / "table.csv").set_index(["design", "column"])
    md, tex = (out / "table.md").read_text(), (out / "table.tex").read_text()
    assert "| Top-10 % ACE (RUDY) |" in md and r"Top-10 \% ACE (RUDY)" in tex and "the paper reports no" in md
    assert json.loads((out / "table.json").read_text())["metrics"] == ["hpwl", "congestion"]
    for col, method in (("MacroDiff+", "macrodiff-paper"), ("ChipDiffusion", f"pl:{bl}/bigblue3.macros.pl")):
        ace = [json.loads((seed_dir(runs, "bigblue3", method, s) / "metrics.json").read_text())["congestion"]["ace_10"]
               for s in (0, 1)]
        row = summary.loc[("bigblue3", col)]
        assert np.isclose(row["ace_10_mean"], np.mean(ace)) and np.isclose(row["ace_10_std"], np.std(ace, ddof=1))
        cell = congestion_cell(np.mean(ace), np.std(ace, ddof=1))
        assert cell.count("±") == 1 and f"| {cell} |" in md  # the preset's cell, as flow table prints it
        table = table_of_runs(runs, ["bigblue3"], [method], [0, 1], tmp_path / f"{col}.csv",
                              metrics=("hpwl", "congestion"))[2]["md"].read_text()
        assert f"| bigblue3 | {cell} |" in table  # flow table --metrics hpwl,congestion: the same figure
    assert "| adaptec1 | MacroDiff+ | 0 | not run | 69.10 ± 1.00 (68.10) | - | - | 1.068 | not run |" in md
    again = CliRunner().invoke(cli, args(tmp_path / "d"))
    assert again.exit_code == 0 and "ran 0 seeds" in again.output, again.output  # HPWL only, by default
    assert all("ACE" not in (tmp_path / "d" / f"table.{ext}").read_text() for ext in ("md", "tex", "json"))
    bad = CliRunner().invoke(cli, [*args(out), "--metrics", "hpwl,wirelength"])
    assert bad.exit_code == 2 and "unknown ['wirelength']" in bad.output


def test_table_preset_passes_metrics(monkeypatch):
    """`flow table --preset NAME --metrics hpwl,congestion` hands the metrics to `flow paper`'s code path."""
    import flow.commands.paper as paper_cmd

    got = {}
    monkeypatch.setattr(paper_cmd, "run_paper", lambda name, kw, **rest: got.update(name=name, **rest))
    r = CliRunner().invoke(cli, ["table", "--preset", "ablation-guidance", "--metrics", "hpwl,congestion"])
    assert r.exit_code == 0, r.output
    assert got["name"] == "ablation-guidance" and got["metrics"] == ("hpwl", "congestion")
    assert PRESETS["ablation-guidance"].with_metrics(got["metrics"]).metrics == ("displacement", "hpwl", "congestion")
    listed = CliRunner().invoke(cli, ["paper", "runtime", "--list", "--metrics", "congestion"])
    assert "metrics sample_seconds, congestion" in listed.output
