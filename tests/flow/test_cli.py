"""The `run`, `methods` and `table` commands through the command line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest


def flow_cmd(*args, cwd, env=None, timeout=300):
    env = {**os.environ, "OMP_NUM_THREADS": "1", **(env or {})}
    return subprocess.run([sys.executable, "-m", "flow.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_methods_lists_registry(tmp_path):
    r = flow_cmd("methods", cwd=tmp_path)
    assert r.returncode == 0
    for name in ("initial", "random", "dreamplace-mixed", "macrodiff", "pl:PATH"):
        assert name in r.stdout


def test_run_bad_input_is_a_clear_error(gen_aux, tmp_path):
    r = flow_cmd("run", str(gen_aux), "--method", "nope", "--device", "cpu", cwd=tmp_path)
    assert r.returncode == 1 and "unknown method 'nope'" in r.stderr
    r = flow_cmd("run", str(gen_aux), "--method", "initial", "--device", "cpu", "--placer-params", "{bad",
                 cwd=tmp_path)
    assert r.returncode == 1 and "not valid JSON" in r.stderr


def test_table_runs_missing_and_collects(gen_aux, tmp_path):
    fast = json.dumps({"max_iterations": 30, "min_iterations": 10, "detailed": False, "gp_fail_overflow": 1.0})
    args = ["table", "--designs", str(gen_aux), "--methods", "initial,random,dreamplace-mixed", "--seeds", "1",
            "--placer", "builtin", "--device", "cpu", "--no-plots", "--runs", "runs", "--out", "t/table.csv",
            "--jobs", "2", "--no-progress", "--placer-params", fast]
    r = flow_cmd(*args, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "ran 3 seeds (0 failed)" in r.stdout
    csv = pd.read_csv(tmp_path / "t" / "table.csv")
    assert list(csv["method"]) == ["initial", "random", "dreamplace-mixed"]
    assert (csv["n"] == 1).all() and (csv["failures"] == 0).all() and (csv["placer"] == "builtin").all()
    assert csv["legal_all"].all() and (csv["ratio_to_best"] >= 1).all() and (csv["ratio_to_best"] == 1).any()
    assert (tmp_path / "t" / "table.md").exists() and (tmp_path / "t" / "table.tex").exists()
    # a second call runs nothing and collects the same numbers
    r2 = flow_cmd(*args, cwd=tmp_path)
    assert r2.returncode == 0 and "ran 0 seeds" in r2.stdout
    assert pd.read_csv(tmp_path / "t" / "table.csv")["mean"].tolist() == csv["mean"].tolist()


def test_killed_run_resumes_from_last_finished_stage(gen_aux, tmp_path):
    import signal
    import time

    params = json.dumps({"max_iterations": 40, "min_iterations": 10, "detailed": False, "gp_fail_overflow": 1.0})
    args = [sys.executable, "-m", "flow.cli", "run", str(gen_aux), "--method", "random", "--placer", "builtin",
            "--device", "cpu", "--no-plots", "--out", "runs", "--placer-params", params]
    folder = tmp_path / "runs" / "tiny" / "random" / "seed0"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None:
        log = folder / "run.log"
        if log.exists() and "place: running" in log.read_text():
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    if (folder / "03-place.manifest.json").exists():
        pytest.skip("place finished before the kill landed")
    assert (folder / "02-legalize.manifest.json").exists() and not (folder / "metrics.json").exists()
    r = flow_cmd(*args[3:], cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "sample   skipped" in r.stderr and "legalize skipped" in r.stderr and "place    done" in r.stderr
    met = json.loads((folder / "metrics.json").read_text())
    assert met["legal"] is True
    # the run's table (mean / std / best over its seeds) beside the seed folders
    table = pd.read_csv(folder.parent / "table.csv")
    assert table.loc[0, "n"] == 1 and table.loc[0, "mean"] == pytest.approx(met["hpwl"], rel=1e-5)
    assert "table.csv" in r.stdout and (folder.parent / "table.md").exists()


def test_run_defaults_to_macrodiff_and_a_missing_pl_is_a_user_error(gen_aux, tmp_path):
    h = flow_cmd("run", "--help", cwd=tmp_path)
    assert "default: macrodiff" in h.stdout.replace("\n", " ").replace("  ", " ")
    for cmd in (["run", str(gen_aux), "--method", "pl:missing.pl"],
                ["table", "--designs", str(gen_aux), "--methods", "initial,pl:missing.pl"]):
        r = flow_cmd(*cmd, cwd=tmp_path)
        assert r.returncode == 1 and "missing.pl: placement file not found" in r.stderr, r.stderr
        assert not (tmp_path / "runs").exists()  # nothing ran


def test_a_macro_far_outside_the_die_is_a_warning_naming_it(gen_aux, tmp_path):
    from flow.bookshelf import read_design

    d = read_design(gen_aux)
    m = np.flatnonzero(d.macro_mask & d.movable)[0]
    lines = [f"{d.node_names[m]} 99999 -5000 : N"]
    f = tmp_path / "far.pl"
    f.write_text("UCLA pl 1.0\n" + "\n".join(lines) + "\n")
    r = flow_cmd("run", str(gen_aux), "--method", f"pl:{f}", "--placer", "builtin", "--no-plots", "-q",
                 "--device", "cpu", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "macros sampled outside the core were legalized back into it" in r.stderr
    assert f"{d.node_names[m]} by " in r.stderr
