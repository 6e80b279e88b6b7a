"""`flow run --placer dreamplace` against the DREAMPlace stand-in program (tests/dreamplace_standin)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.flow.test_cli import flow_cmd

STANDIN = Path(__file__).resolve().parents[1] / "dreamplace_standin"
if not (STANDIN / "dreamplace" / "Placer.py").exists():
    pytest.skip("DREAMPlace stand-in not available", allow_module_level=True)


def test_dreamplace_placer_and_its_failures(gen_aux, tmp_path):
    env = {"DREAMPLACE_ROOT": str(STANDIN)}
    args = ["run", str(gen_aux), "--method", "random", "--seeds", "2", "--no-plots", "--device", "cpu",
            "--out", "runs", "--timeout", "60", "-q"]
    r = flow_cmd(*args, cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "placer: dreamplace (auto: DREAMPlace found at" in r.stdout
    m = json.loads((tmp_path / "runs" / "tiny" / "random" / "seed0" / "metrics.json").read_text())
    assert m["placer"] == "dreamplace" and m["legal"] is True and m["dreamplace_whpwl"] > 0
    params = json.loads((tmp_path / "runs" / "tiny" / "random" / "seed0" / "03-place.json").read_text())
    assert params["placer_params"]["random_seed"] is not None and params["placer_params"]["gpu"] == 0
    # an illegal DREAMPlace result fails the seeds (recorded) and the command
    bad = flow_cmd(*args, "--force", cwd=tmp_path, env={**env, "DREAMPLACE_STANDIN_MODE": "illegal"})
    assert bad.returncode == 1 and "2 of 2 seeds failed" in bad.stderr
    m = json.loads((tmp_path / "runs" / "tiny" / "random" / "seed1" / "metrics.json").read_text())
    assert m["status"] == "failed" and m["stage"] == "place" and m["error"] == "ExternalToolError"
    # --placer dreamplace without an install is a clear error
    none = flow_cmd(*args, "--placer", "dreamplace", cwd=tmp_path, env={"DREAMPLACE_ROOT": str(tmp_path)})
    assert none.returncode == 1 and "DREAMPlace is not installed" in none.stderr
