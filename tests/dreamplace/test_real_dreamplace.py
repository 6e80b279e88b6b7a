"""Against the real DREAMPlace (third_party/dreamplace/install or $DREAMPLACE_ROOT): skipped, with the
reason, where none is installed. Build one with third_party/dreamplace/build.sh --src DIR."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from flow.dreamplace import find_dreamplace, parse_log, run_dreamplace
from tests.conftest import REFERENCE
from tests.flow.test_cli import flow_cmd

ROOT = find_dreamplace()
pytestmark = pytest.mark.skipif(ROOT is None, reason="the real DREAMPlace is not installed "
                                "(third_party/dreamplace/build.sh --src DIR, or DREAMPLACE_ROOT)")


def _reference(design: str, run: str) -> float:
    with open(REFERENCE / "dreamplace-iccad04" / "reference.csv") as f:
        return next(float(r["hpwl_exact"]) for r in csv.DictReader(f) if r["design"] == design and r["run"] == run)


def test_fixed_macros_ibm01_matches_the_reference(ibm01, tmp_path):
    """Cells around DREAMPlace's own ibm01 macros: legal, macros untouched; with the reference run's seed and
    thread count its HPWL (to 1e-6 on the reference's machine, within 1 % on another: DREAMPlace's float sums
    differ between machines); the adapter's log parser reads the real log."""
    from flow.methods.registry import get_method
    from flow.metrics import hpwl
    from flow.metrics.legality import check_legality

    macros_pl = REFERENCE / "dreamplace-iccad04" / "ibm01.macros.pl"  # macros only: the pl: method reads it
    start = get_method(f"pl:{macros_pl}").sample(ibm01, seed=0, device="cpu", work_dir=tmp_path,
                                                 options={}).placement
    mac = ibm01.macro_mask
    res = run_dreamplace(ibm01, start, fixed=ibm01.fixed | mac, work_dir=tmp_path, seed=0, device="cpu", timeout=900,
                         overrides={"num_threads": 1})
    assert np.array_equal(res.placement.x[mac], start.x[mac]) and np.array_equal(res.placement.y[mac], start.y[mac])
    assert check_legality(ibm01, res.placement).legal
    # the same build, input and seed reproduce the reference run to 1e-6 on its machine; on this 2-core one
    # DREAMPlace's float sums end 0.3 % lower (2,360,590 against 2,368,044)
    assert hpwl(ibm01, res.placement) == pytest.approx(_reference("ibm01", "fixed_macros"), rel=0.01)
    rep = parse_log(res.log_path.read_text())
    assert rep.ok and rep.iterations > 100 and rep.legalized and rep.detailed
    assert rep.whpwl == pytest.approx(res.whpwl)


@pytest.fixture(scope="module")
def gen_aux(tmp_path_factory):
    from flow.generate import generate_design, write_generated

    d, ref = generate_design(cells=1500, macros=8, pads=30, seed=3, name="tiny")
    return write_generated(tmp_path_factory.mktemp("gen"), d, ref)


def _metrics(runs):
    return json.loads(next(runs.rglob("metrics.json")).read_text())


def test_mixed_size_is_one_run_through_the_flow(gen_aux, tmp_path):
    """`dreamplace-mixed`: DREAMPlace's mixed-size placement is the final placement (not placed again)."""
    from flow.bookshelf import read_design, read_placement

    r = flow_cmd("run", str(gen_aux), "--method", "dreamplace-mixed", "--placer", "dreamplace", "--seeds", "1",
                 "--no-plots", "--device", "cpu", "--out", "runs", "-q", cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    m = _metrics(tmp_path / "runs")
    assert m["legal"] is True and m["placer"] == "dreamplace" and m["placed_by"] == "sample"
    assert m["repaired_in_finalize"] is False and "dreamplace_illegal" not in m
    assert m["hpwl"] == pytest.approx(m["dreamplace_whpwl"], rel=0.02)  # DREAMPlace's own figure, same run
    folder = next((tmp_path / "runs").rglob("metrics.json")).parent
    d = read_design(gen_aux)
    a, b = read_placement(folder / "01-sample.pl", d), read_placement(folder / "04-final.pl", d)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y)
    assert json.loads((folder / "03-place.json").read_text())["passed_through"] is True


def test_ibm06_mixed_size_illegal_result_is_repaired_and_marked(tmp_path):
    """DREAMPlace's mixed-size ibm06 (2 threads) ends `Independent set matching legal flag = 0` with
    macro-macro overlaps (reference.csv's machine: two, shifted 21 and 9 sites; this 2-core machine, the same
    build and input: one, DREAMPlace's 2-thread sums differ between machines): the finalize stage repairs them
    with the macro legalizer, metrics.json says what moved; the log parser reads it."""
    from tests.conftest import bench_aux

    bench_aux("iccad04/ibm06/ibm06.aux")
    r = flow_cmd("run", "ibm06", "--method", "dreamplace-mixed", "--placer", "dreamplace", "--seeds", "1",
                 "--no-plots", "--device", "cpu", "--out", "runs", "-q", "--placer-params", '{"num_threads": 2}',
                 cwd=tmp_path, timeout=900, env={"FLOW_BENCHMARKS": str(REFERENCE.parent / "benchmarks")})
    assert r.returncode == 0, r.stdout + r.stderr
    m = _metrics(tmp_path / "runs")
    assert m["legal"] is True and m["repaired_in_finalize"] is True, m.get("violations_before_repair")
    assert "Independent set matching legal flag = 0" in m["dreamplace_illegal"][0]
    overlaps = m["violations_before_repair"]["macro_macro_overlaps"]
    assert set(m["violations_before_repair"]) == {"macro_macro_overlaps"} and 1 <= overlaps <= 2
    rep = m["repair"]
    assert 1 <= rep["macros_moved"] <= 8 and rep["macro_displacement_total"] > 0  # this machine: 3 moved
    assert rep["cells_moved"] <= 20
    # reference.csv's machine 5.71e6; this 2-core one, the same build and input, 5.86e6 before the repair
    assert rep["hpwl_before"] == pytest.approx(_reference("ibm06", "mixed_size"), rel=0.05)
    assert "repaired by" in r.stderr and "Independent set matching legal flag = 0" in r.stderr
    assert m["hpwl"] == pytest.approx(_reference("ibm06", "mixed_size"), rel=0.05)
    log = parse_log((tmp_path / "runs" / "ibm06" / "dreamplace-mixed" / "seed0" / "sample" /
                     "dreamplace.log").read_text())
    assert log.illegal_kinds == ["legal flag 0"] and log.legalized and log.detailed
    assert any("overlap node" in line for line in log.check_errors)
    assert log.whpwl == pytest.approx(m["dreamplace_whpwl"])


# the blocked design's overflow never reaches stop_overflow: 100 iterations on a 32-bin grid, not 1000 on 256
SHORT = {"num_bins_x": 32, "num_bins_y": 32, "global_place_stages": [
    {"num_bins_x": 32, "num_bins_y": 32, "iteration": 100, "learning_rate": 0.01, "wirelength": "weighted_average",
     "optimizer": "nesterov", "Llambda_density_weight_iteration": 1, "Lsub_iteration": 1}]}


def _blocked(tmp_path):
    """A generated design whose one macro is FIXED across every row, leaving room for half of the cells
    (a macro over the whole core makes DREAMPlace crash: ZeroDivisionError, no free area)."""
    from flow.bookshelf import write_design
    from flow.generate import generate_design

    d, _ = generate_design(cells=200, macros=1, pads=8, seed=3, name="blocked")
    m = np.flatnonzero(d.macro_mask)[0]
    xl, yl, xh, yh = d.core
    cells = d.cell_mask & d.movable
    free = np.ceil(0.5 * float((d.width[cells] * d.height[cells]).sum()) / (yh - yl))
    d.width[m], d.height[m] = xh - xl - free, yh - yl
    p = d.placement.copy()
    p.x[m], p.y[m] = xl, yl
    p.fixed_flag[m] = True
    return write_design(d.with_placement(p), tmp_path / "blocked", placement=p)


@pytest.mark.parametrize("method, stage", [("initial", "place"), ("dreamplace-mixed", "finalize")])
def test_a_blocking_macro_fails_the_seed_with_the_log_line(tmp_path, method, stage):
    """DREAMPlace cannot place the cells: around fixed macros its illegal result fails the place stage; as a
    mixed-size result it reaches finalize, which cannot repair it either. Both name DREAMPlace's line."""
    from flow.bookshelf import read_design
    from flow.stages.runner import RunConfig, resolve, run_seed

    aux = _blocked(tmp_path)
    cfg = resolve(RunConfig(method=method, placer="dreamplace", device="cpu", out=tmp_path / "runs", plots=False,
                            timeout=600, placer_params=SHORT))
    r = run_seed(read_design(aux), cfg, 0)
    assert r.status == "failed" and r.stage == stage
    m = json.loads((r.folder / "metrics.json").read_text())
    assert "DREAMPlace" in m["reason"] and ("legal flag = 0" in m["reason"] or "greedy legalization" in m["reason"])
    if stage == "place":
        assert m["error"] == "ExternalToolError" and "dreamplace.log" in m["reason"]
    else:
        assert m["error"] == "PlacementError" and "cannot repair it" in m["reason"]


def test_doctor_proves_dreamplace_works_in_seconds(tmp_path):
    r = flow_cmd("doctor", cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if "tiny design" in x)
    assert "legal True" in line and line.endswith("-> works")
    assert float(line.split(", ")[-1].split(" s")[0]) < 60


def test_placer_bench_side_by_side_on_ibm01(tmp_path):
    """`flow bench --suite placer` with the real DREAMPlace: both placers on the same input in one run,
    DREAMPlace's HPWL within 1% of the reference run, ratios taken against it."""
    from flow.placer.bench import run_placer_bench

    row = run_placer_bench(["ibm01"], "fixed", work=tmp_path)[0]
    assert row["reference"] == "live" and row["ok"] and row["dreamplace_ok"] and row["dreamplace_legal"]
    assert row["dreamplace_hpwl"] == pytest.approx(_reference("ibm01", "fixed_macros"), rel=0.01)
    assert row["hpwl_ratio"] == pytest.approx(row["hpwl"] / row["dreamplace_hpwl"], rel=1e-3)
    assert row["dreamplace_peak_mb"] > 50 and row["cpu_ratio"] > 0


def test_the_ibm06_early_stop_case_is_caught(tmp_path):
    """../shared/cases/ibm06-dreamplace-early-stop.pl: DREAMPlace's global placement stops at overflow 0.967
    (1 thread). The flow reads the last overflow from its log, warns, retries from another seed; the seed ends
    either converged after the retry (gp_retried recorded) or failed with the reason, never ok at 6.2e7."""
    from tests.conftest import BENCH

    case = BENCH.parent / "cases" / "ibm06-dreamplace-early-stop.pl"
    if not case.is_file():
        pytest.skip(f"{case} not available")
    r = flow_cmd("run", "ibm06", "--method", f"pl:{case}", "--placer", "dreamplace", "--benchmarks", str(BENCH),
                 "--no-plots", "--device", "cpu", "--out", "runs", "-q", "--placer-params", '{"num_threads": 1}',
                 cwd=tmp_path, timeout=1800)
    m = _metrics(tmp_path / "runs")
    if m["status"] == "ok":
        assert m["gp_converged"] is True and m["place_info"].get("gp_retried") and m["hpwl"] < 1.5e7
    else:
        assert r.returncode != 0 and "far above its stop overflow" in m["reason"]
