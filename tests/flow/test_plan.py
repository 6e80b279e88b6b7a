"""The grid planner (flow.stages.plan): the one test of a finished seed, and a finished seed is never run again
(its stage manifests, metrics.json and run.log are not touched), through flow table's and a preset's planning."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from flow.presets.definitions import MACRODIFF_BENCH
from flow.presets.plan import PresetChoice, default_baselines, plan_cells
from flow.stages.folders import METRICS, RUN_LOG, stage_file
from flow.stages.plan import Cell, is_finished, method_grid, missing_tasks
from flow.stages.runner import RunConfig, resolve
from flow.tables import run_missing
from tests.conftest import BENCH


def _stamps(folder: Path) -> dict[Path, tuple[int, bytes]]:
    """Every file of a seed folder (manifests, stage outputs, metrics.json, run.log): mtime and bytes."""
    return {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(folder.iterdir()) if p.is_file()}


def _finished_folder(folder: Path, placer: str = "trivial", status: str = "ok") -> Path:
    folder.mkdir(parents=True)
    (folder / METRICS).write_text(json.dumps({"status": status, "placer": placer, "hpwl": 1.0}))
    stage_file(folder, "evaluate", "manifest").write_text("{}")
    return folder


def test_is_finished_is_ok_same_placer_and_evaluated(tmp_path):
    cfg = RunConfig(method="initial", placer="trivial")
    assert is_finished(_finished_folder(tmp_path / "ok"), cfg)
    assert not is_finished(_finished_folder(tmp_path / "other", placer="builtin"), cfg)
    assert not is_finished(_finished_folder(tmp_path / "failed", status="failed"), cfg)
    no_manifest = _finished_folder(tmp_path / "cut")
    stage_file(no_manifest, "evaluate", "manifest").unlink()
    assert not is_finished(no_manifest, cfg)
    corrupt = _finished_folder(tmp_path / "corrupt")
    (corrupt / METRICS).write_text("{not json")
    assert not is_finished(corrupt, cfg) and not is_finished(tmp_path / "missing", cfg)


def test_finished_seed_is_not_rerun(gen_aux, ref_pl, trivial_placer, tmp_path):
    """flow table's run_missing: seeds 0 and 2 finished, seed 1 failed; the rerun runs seed 1 only and does not
    touch any file of seeds 0 and 2 (manifests, metrics.json, run.log: same mtime, same bytes)."""
    cfg = RunConfig(method="initial", seeds=3, placer=trivial_placer, device="cpu", out=tmp_path / "runs",
                    plots=False, placer_params={"fail_seed": 1})
    first = run_missing([str(gen_aux)], [f"pl:{ref_pl}"], cfg, progress=False)
    assert [(r.seed, r.status) for r in first] == [(0, "ok"), (1, "failed"), (2, "ok")]
    folders = {r.seed: r.folder for r in first}
    before = {s: _stamps(folders[s]) for s in (0, 2)}
    assert all(stage_file(folders[s], "evaluate", "manifest") in before[s] and folders[s] / RUN_LOG in before[s]
               for s in (0, 2))
    log1 = (folders[1] / RUN_LOG).read_text()
    again = run_missing([str(gen_aux)], [f"pl:{ref_pl}"], cfg, progress=False)
    assert [r.seed for r in again] == [1]  # the failed seed is not finished: it runs again
    assert {s: _stamps(folders[s]) for s in (0, 2)} == before
    assert (folders[1] / RUN_LOG).read_text().startswith(log1) and len((folders[1] / RUN_LOG).read_text()) > len(log1)
    cells = method_grid([("tiny", str(gen_aux))], [f"pl:{ref_pl}"], resolve(cfg))
    assert [s for _, _, s in missing_tasks(cells)] == [1]
    assert [s for _, _, s in missing_tasks(cells, force=True)] == [0, 1, 2]
    builtin = resolve(replace(cfg, placer="builtin", placer_params={}))  # another placer: nothing is finished
    cells = method_grid([("tiny", str(gen_aux))], [f"pl:{ref_pl}"], builtin)
    assert [s for _, _, s in missing_tasks(cells)] == [0, 1, 2]


def test_preset_cells_plan_through_the_same_test(tmp_path, monkeypatch):
    """A preset's cells (here macrodiff bench's) are the planner's: missing_tasks drops a finished seed."""
    monkeypatch.setenv("FLOW_BASELINES", str(tmp_path / "bl"))
    base = RunConfig(method="initial", placer="builtin", device="cpu", out=tmp_path / "runs", plots=False)
    choice = PresetChoice(["initial", "mixed"], 2, baselines=default_baselines(None),
                          column_seeds={"mixed": 3})
    cells = plan_cells(MACRODIFF_BENCH, [("d1", "d1.aux")], base, choice)
    assert [(c.column, c.method, c.seeds()) for c in cells] == [("initial", "initial", [0, 1]),
                                                                ("mixed", "dreamplace-mixed", [0, 1, 2])]
    _finished_folder(cells[1].folder(1), placer="builtin")
    assert [(t[1].method, t[2]) for t in missing_tasks(cells)] == [("initial", 0), ("initial", 1),
                                                                   ("dreamplace-mixed", 0), ("dreamplace-mixed", 2)]
    assert isinstance(cells[0], Cell)


def test_one_baselines_lookup(tmp_path, monkeypatch):
    """$FLOW_BASELINES, else baselines/ beside the benchmarks folder (../shared keeps ChipDiffusion's files there)."""
    monkeypatch.setenv("FLOW_BASELINES", str(tmp_path / "mine"))
    assert default_baselines(str(BENCH)) == str(tmp_path / "mine")
    monkeypatch.delenv("FLOW_BASELINES")
    (tmp_path / "benchmarks").mkdir()
    assert default_baselines(str(tmp_path / "benchmarks")) is None
    (tmp_path / "baselines").mkdir()
    assert default_baselines(str(tmp_path / "benchmarks")) == str(tmp_path / "baselines")
    monkeypatch.setenv("FLOW_BENCHMARKS", str(tmp_path / "benchmarks"))
    assert default_baselines(None) == str(tmp_path / "baselines")
    if (BENCH.parent / "baselines" / "chipdiffusion-iccad04" / "ibm01.macros.pl").is_file():
        v = MACRODIFF_BENCH.variant("chipdiffusion")
        method = v.run_method("ibm01", default_baselines(str(BENCH)))
        assert method == f"pl:{BENCH.parent}/baselines/chipdiffusion-iccad04/ibm01.macros.pl"
        assert Path(method[3:]).is_file()
