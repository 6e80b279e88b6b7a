"""End to end with the built-in placer: `flow run ibm02 --method pl:FILE` (MaskPlace centres), a killed
run that resumes, `dreamplace-mixed`, and `flow table` through the command line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from tests.conftest import BENCH, bench_aux

# machinery, not quality (a GP cut this short has not converged: gp_fail_overflow 1 keeps the seed)
FAST = {"max_iterations": 30, "min_iterations": 10, "detailed": False, "gp_fail_overflow": 1.0}


def flow_cmd(*args, cwd, timeout=300):
    env = {**os.environ, "FLOW_BENCHMARKS": str(BENCH), "OMP_NUM_THREADS": "1", "FLOW_PLACER_PARAMS": json.dumps(FAST)}
    return subprocess.run([sys.executable, "-m", "flow.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_ibm02_maskplace_file_two_seeds(tmp_path):
    from flow.bookshelf import read_design, read_placement
    from flow.metrics import check_legality

    aux = bench_aux("iccad04/ibm02/ibm02.aux")
    d = read_design(aux)
    m = np.flatnonzero(d.macro_mask & d.movable)
    w, h = d.oriented_size()
    # MaskPlace / WireMask-BBO style: macro centres, `name x y`, no header, no orientation
    lines = [f"{d.node_names[i]} {d.placement.x[i] + w[i] / 2:.3f} {d.placement.y[i] + h[i] / 2:.3f}" for i in m]
    f = tmp_path / "ibm02.maskplace.pl"
    f.write_text("\n".join(lines) + "\n")
    r = flow_cmd("run", "ibm02", "--method", f"pl:{f}", "--seeds", "2", "--placer", "builtin", "--device", "cpu",
                 "--no-plots", "--out", str(tmp_path / "runs"), cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "placer: builtin" in r.stdout
    for s in (0, 1):
        folder = tmp_path / "runs" / "ibm02" / "pl-ibm02.maskplace" / f"seed{s}"
        met = json.loads((folder / "metrics.json").read_text())
        assert met["status"] == "ok" and met["legal"] is True
        assert met["method_info"]["coords"] == "centre" and met["method_info"]["macros_placed"] == len(m)
        assert met["macros_missed"] == 0
        final = read_placement(folder / "04-final.pl", d)
        assert check_legality(d, final).legal
        assert np.array_equal(final.x[d.pad_mask], d.placement.x[d.pad_mask])
        assert np.array_equal(final.y[d.pad_mask], d.placement.y[d.pad_mask])
    # resume: nothing reruns
    r2 = flow_cmd("run", "ibm02", "--method", f"pl:{f}", "--seeds", "2", "--placer", "builtin", "--device", "cpu",
                  "--no-plots", "--out", str(tmp_path / "runs"), cwd=tmp_path)
    assert r2.returncode == 0 and "done in" not in r2.stderr and r2.stderr.count("skipped") == 10
