"""The stage runner: outputs, manifests, resume, interrupted runs, --force, failed seeds."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from flow.bookshelf import read_placement
from flow.stages.dispatch import run_tasks
from flow.stages.runner import RunConfig, resolve, run_seed, seed_dir

STAGE_FILES = ["01-sample.pl", "02-legalize.pl", "03-place.pl", "04-final.pl", "metrics.json"]


@pytest.fixture
def cfg(tmp_path, ref_pl, trivial_placer):
    return resolve(RunConfig(method=f"pl:{ref_pl}", seeds=2, placer=trivial_placer, device="cpu",
                             out=tmp_path / "runs", plots=False))


def test_full_run_resume_and_force(gen_design, cfg):
    d = gen_design
    first = [run_seed(d, cfg, s) for s in cfg.seed_list()]
    assert [r.status for r in first] == ["ok", "ok"]
    folder = first[0].folder
    assert folder == seed_dir(cfg.out, "tiny", cfg.method, 0) and folder.name == "seed0"
    for f in STAGE_FILES + ["run.log", "01-sample.json", "03-place.json", "03-place.manifest.json"]:
        assert (folder / f).exists(), f
    assert not list(folder.glob(".*tmp*"))
    m = json.loads((folder / "metrics.json").read_text())
    for k in ("hpwl", "hpwl_weighted", "macro_hpwl", "legal", "macro_displacement_total", "stage_seconds",
              "placer", "versions", "input_hashes"):
        assert k in m, k
    assert m["legal"] is True and m["status"] == "ok" and m["placer"] == "trivial"
    assert set(m["stage_seconds"]) == {"sample", "legalize", "place", "finalize", "evaluate"}
    assert {"python", "numpy", "torch", "flow"} <= set(m["versions"])
    assert any(k.startswith("method:") for k in m["input_hashes"]) and "design.nets" in m["input_hashes"]
    assert m["method_info"]["format"].startswith("bookshelf")
    sample_params = json.loads((folder / "01-sample.json").read_text())
    assert sample_params["stage"] == "sample" and sample_params["method_params"]["pads"] == "fixed"
    place_params = json.loads((folder / "03-place.json").read_text())
    assert place_params["placer"] == "trivial" and "reference" in place_params["placer_params"]["rule"]
    final = read_placement(folder / "04-final.pl", d)
    assert np.array_equal(final.x[d.pad_mask], d.placement.x[d.pad_mask])

    again = run_seed(d, cfg, 0)
    assert again.ran == [] and again.skipped == ["sample", "legalize", "place", "finalize", "evaluate"]
    assert "skipped" in (folder / "run.log").read_text()

    forced = run_seed(d, replace(cfg, force=True), 0)
    assert forced.ran == ["sample", "legalize", "place", "finalize", "evaluate"]
    assert "because --force" in (folder / "run.log").read_text()


def test_interrupted_place_resumes(gen_design, cfg):
    d = gen_design
    assert run_seed(d, cfg, 0).status == "ok"
    folder = seed_dir(cfg.out, "tiny", cfg.method, 0)
    # a kill during `place` leaves (at most) its output without a manifest, and nothing after it
    (folder / "03-place.manifest.json").unlink()
    (folder / "04-final.pl").unlink()
    (folder / "04-finalize.manifest.json").unlink()
    r = run_seed(d, cfg, 0)
    assert r.skipped[:2] == ["sample", "legalize"] and r.ran[0] == "place"
    log = (folder / "run.log").read_text()
    assert "place: running, because no manifest" in log
    # a damaged output is noticed
    (folder / "02-legalize.pl").write_text("garbage")
    r = run_seed(d, cfg, 0)
    assert r.ran[0] == "legalize" and "output modified: 02-legalize.pl" in (folder / "run.log").read_text()
    # a parameter change reruns from the stage that uses it, and says which
    r = run_seed(d, replace(cfg, placer_params={"knob": 1}), 0)
    assert r.skipped[:2] == ["sample", "legalize"] and r.ran[0] == "place"
    assert "params changed: placer_params.knob" in (folder / "run.log").read_text()


def test_failed_seed_does_not_stop_others(gen_aux, cfg):
    bad = replace(cfg, placer_params={"fail_seed": 0})
    res = run_tasks([(str(gen_aux), bad, s) for s in (0, 1)])
    assert [r.status for r in res] == ["failed", "ok"]
    m = json.loads((res[0].folder / "metrics.json").read_text())
    assert m["status"] == "failed" and m["stage"] == "place" and "told to fail seed 0" in m["reason"]
    assert m["error"] == "PlacementError"
    # the failed stage reruns next time; the stages before it are kept
    again = run_tasks([(str(gen_aux), cfg, 0)])[0]
    assert again.status == "ok" and again.skipped == ["sample", "legalize"]


def test_finalize_repairs_an_illegal_place(gen_design, cfg):
    from flow.metrics import check_legality

    jit = replace(cfg, placer_params={"jitter": 0.5})  # every cell off the site grid
    r = run_seed(gen_design, jit, 0)
    assert r.status == "ok", r.reason
    assert r.metrics["legal"] is True and r.metrics["repaired_in_finalize"] is True
    final = read_placement(r.folder / "04-final.pl", gen_design)
    assert check_legality(gen_design, final).legal
    assert "repairing" in (r.folder / "run.log").read_text()


def test_code_change_reruns_the_stage(gen_design, cfg, tmp_path, monkeypatch):
    from flow.stages.steps import default_stages

    mod = tmp_path / "flowtest_codemod.py"
    mod.write_text("VALUE = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    stages = [replace(st, code=lambda ctx: ("flowtest_codemod",)) if st.name == "finalize" else st
              for st in default_stages()]
    assert run_seed(gen_design, cfg, 0, stages=stages).status == "ok"
    man = json.loads((seed_dir(cfg.out, "tiny", cfg.method, 0) / "02-legalize.manifest.json").read_text())
    assert "code:flow.macrolegal" in man["inputs"]
    assert run_seed(gen_design, cfg, 0, stages=stages).ran == []
    mod.write_text("VALUE = 2\n")
    r = run_seed(gen_design, cfg, 0, stages=stages)
    assert r.ran[0] == "finalize" and r.skipped[:3] == ["sample", "legalize", "place"]
    assert "input changed: code:flowtest_codemod" in (r.folder / "run.log").read_text()
