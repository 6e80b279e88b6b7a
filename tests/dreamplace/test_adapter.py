"""The DREAMPlace adapter against the stand-in program (tests/dreamplace_standin), which honours
DREAMPlace's interface, strict Bookshelf parser, output layout and log lines."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flow.bookshelf import read_design
from flow.design import ORIENT_CODE
from flow.dreamplace import UPSTREAM_COMMIT, bins_for, find_dreamplace, parse_log, render_params, run_dreamplace
from flow.dreamplace.params import apply_overrides, design_name, known_keys, result_path
from flow.errors import ExternalToolError, FlowError
from flow.metrics import hpwl
from tests.conftest import bench_aux

STANDIN = Path(__file__).resolve().parents[1] / "dreamplace_standin"


@pytest.fixture
def standin(monkeypatch):
    monkeypatch.setenv("DREAMPLACE_ROOT", str(STANDIN))
    monkeypatch.delenv("DREAMPLACE_STANDIN_MODE", raising=False)
    return STANDIN


def tiny_design(tmp_path: Path):
    """A 6-row design: 40 cells, one fixed macro, 4 pads (ICCAD04-like: pads terminal, no /FIXED)."""
    d = tmp_path / "tiny"
    d.mkdir()
    rng = np.random.default_rng(0)
    cells = [f"c{i}" for i in range(40)]
    nodes = ["UCLA nodes 1.0", "NumNodes : 45", "NumTerminals : 4"]
    nodes += [f"{c} {int(rng.integers(2, 6))} 10" for c in cells] + ["m0 20 30"]
    nodes += [f"p{i} 1 1 terminal" for i in range(4)]
    nets = ["UCLA nets 1.0", "NumNets : 20", "NumPins : 60"]
    for k in range(20):
        members = [cells[2 * k], cells[(2 * k + 1) % 40], "m0" if k % 3 == 0 else f"p{k % 4}"]
        nets.append("NetDegree : 3")  # no net name, pad pins without offsets: DREAMPlace rejects this
        nets += [f"  {m} B" if m.startswith("p") else f"  {m} B : 0.5 -1" for m in members]
    pl = ["UCLA pl 1.0"] + [f"{c} 0 0 : N" for c in cells] + ["m0 40 10 : N"]
    pl += [f"p{i} {x} {y} : N" for i, (x, y) in enumerate([(-1, 0), (100, 0), (-1, 59), (100, 59)])]
    scl = ["UCLA scl 1.0", "NumRows : 6"]
    for r in range(6):
        scl += ["CoreRow Horizontal", f" Coordinate : {10 * r}", " Height : 10", " Sitewidth : 1", " Sitespacing : 1",
                " Siteorient : N", " Sitesymmetry : Y", " SubrowOrigin : 0 NumSites : 100", "End"]
    for ext, lines in (("nodes", nodes), ("nets", nets), ("pl", pl), ("scl", scl)):
        (d / f"tiny.{ext}").write_text("\n".join(lines) + "\n")
    (d / "tiny.aux").write_text("RowBasedPlacement : tiny.nodes tiny.nets tiny.pl tiny.scl\n")
    return read_design(d / "tiny.aux")


def run(design, tmp_path, **kw):
    fixed = design.fixed | design.macro_mask
    args = {"fixed": fixed, "work_dir": tmp_path / "dp", "seed": 0, "device": "cpu", "timeout": 60.0}
    return run_dreamplace(design, design.placement, **{**args, **kw})


def test_find_dreamplace(standin, monkeypatch, tmp_path):
    assert find_dreamplace() == STANDIN.resolve()
    assert find_dreamplace(tmp_path) is None
    monkeypatch.setenv("DREAMPLACE_ROOT", str(tmp_path))
    assert find_dreamplace() is None
    with pytest.raises(ExternalToolError, match="not found"):
        run(tiny_design(tmp_path), tmp_path)


def test_success_ibm01(standin, tmp_path):
    d = read_design(bench_aux("iccad04/ibm01/ibm01.aux"))
    fixed = d.fixed | d.macro_mask
    res = run(d, tmp_path, seed=3)
    p, q = d.placement, res.placement
    # macros and pads untouched, orientation included; movable cells come back in orientation N
    np.testing.assert_array_equal(q.x[fixed], p.x[fixed])
    np.testing.assert_array_equal(q.y[fixed], p.y[fixed])
    np.testing.assert_array_equal(q.orient[fixed], p.orient[fixed])
    assert (q.orient[~fixed] == ORIENT_CODE["N"]).all()
    gp = (tmp_path / "dp" / "results" / "ibm01" / "ibm01.gp.pl").read_text()
    assert " : FS" in gp  # the stand-in writes FS on odd rows, as DREAMPlace does
    # the logged wHPWL is the flow's own exact HPWL of the result (fixed nodes' orientations turned by DREAMPlace)
    assert res.whpwl == pytest.approx(hpwl(d, q, weighted=True), rel=1e-5)
    xl, yl, xh, yh = d.core
    cells = ~fixed
    assert (q.x[cells] >= xl).all() and (q.x[cells] + d.width[cells] <= xh).all()
    assert np.isin(q.y[cells], d.rows.y).all()
    params = json.loads(res.params_path.read_text())
    assert params["random_seed"] == 1003 and params["gpu"] == 0
    assert params["num_bins_x"] == params["num_bins_y"] == 256
    assert res.log_path.read_text().count("wHPWL") > 10
    assert res.seconds > 0 and isinstance(res.version, str)


def test_written_bookshelf_passes_strict_parser(standin, tmp_path):
    """ISPD02 ibm01 (unnamed nets, pins without offsets, node-weight .wts) and the tiny design are
    rejected as they are by the stand-in, accepted once the adapter normalized them."""
    aux = bench_aux("ispd02/ibm01/ibm01.aux")
    params = render_params(aux_input=str(aux), result_dir=str(tmp_path / "raw"), gpu=0, num_threads=1, seed=0,
                           num_bins=256)
    pj = tmp_path / "raw.json"
    pj.write_text(json.dumps(params))
    r = subprocess.run([sys.executable, "dreamplace/Placer.py", str(pj)], cwd=STANDIN, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode != 0 and "NetDegree line without a net name" in r.stdout
    d = read_design(aux)
    res = run(d, tmp_path)
    assert np.isfinite(res.whpwl)
    tiny = tiny_design(tmp_path)
    res = run(tiny, tmp_path / "t")
    assert res.whpwl == pytest.approx(hpwl(tiny, res.placement, weighted=True), rel=1e-5)


def _standin(params_path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "dreamplace/Placer.py", str(params_path)], cwd=STANDIN,
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    ("ext", "old", "new", "error"),
    [
        ("nets", r"(NetDegree : \d+) \S+", r"\1", "NetDegree line without a net name"),
        ("nets", r" B : 0\.5 -1", " B", "pin line without ': dx dy'"),
        ("nets", r" B : 0\.5 -1", " B : 5e-1 -1", "exponent"),
        ("wts", r"UCLA wts 1\.0\n", "UCLA wts 1.0\nc0 2\n", "failed to find net c0"),  # node-weight .wts
        ("pl", r"(p0\s+-1\s+0\s+:\s+N) /FIXED", r"\1", "Assertion"),  # `terminal` alone does not fix a pad
    ],
)
def test_standin_is_as_strict_as_dreamplace(tmp_path, ext, old, new, error):
    """One DREAMPlace-incompatible change at a time to a normalized copy: the stand-in rejects each."""
    from flow.dreamplace.adapter import write_input

    d = tiny_design(tmp_path)
    aux = write_input(d, d.placement, d.fixed | d.macro_mask, tmp_path / "in")
    params = render_params(aux_input=str(aux), result_dir=str(tmp_path / "r"), gpu=0, num_threads=1, seed=0,
                           num_bins=64)
    pj = tmp_path / "p.json"
    pj.write_text(json.dumps(params))
    assert _standin(pj).returncode == 0
    f = aux.with_suffix(f".{ext}")
    text = f.read_text()
    assert re.search(old, text)
    f.write_text(re.sub(old, new, text, count=1))
    r = _standin(pj)
    assert r.returncode != 0 and error in r.stdout + r.stderr


@pytest.mark.parametrize(
    ("mode", "match"),
    [
        ("illegal", "illegal result.*greedy legalization failed.*legality check: .*row 77"),
        ("legal0", "illegal result.*legal flag 0.*K-Reorder legal flag = 0"),
        ("macro_overlap", "macro overlap.*macro legalization failed"),
        ("nan", "diverged.*non-finite wHPWL"),
        ("crash", "exited with status 1"),
        ("abort", "killed by SIGABRT.*ASSERT"),
        ("nooutput", "wrote no result"),
        ("write_fail", "wrote no result.*unable to open .* for write"),
    ],
)
def test_failure_modes_raise(standin, monkeypatch, tmp_path, mode, match):
    d = tiny_design(tmp_path)
    if mode in ("illegal", "nooutput"):
        run(d, tmp_path)  # a good run first: its result must not be mistaken for the failed one's
    monkeypatch.setenv("DREAMPLACE_STANDIN_MODE", mode)
    with pytest.raises(ExternalToolError, match=match) as info:
        run(d, tmp_path)
    assert "--- log tail ---" in str(info.value) and "DREAMPlace" in str(info.value)


@pytest.mark.parametrize(("mode", "note"), [("abacus_fallback", "Abacus"), ("macro_recovered", "intermediate")])
def test_recovered_legalization_is_not_a_failure(standin, monkeypatch, tmp_path, mode, note):
    """Abacus failing its check (DREAMPlace keeps the legal greedy result) and an intermediate macro
    overlap WARNING (a later macro-legalization round repairs it) leave a legal result: the run succeeds."""
    d = tiny_design(tmp_path)
    monkeypatch.setenv("DREAMPLACE_STANDIN_MODE", mode)
    res = run(d, tmp_path)
    assert res.report.ok and any(note in n for n in res.report.notes)
    assert [f for _, f in res.report.legal_flags] == [1, 1, 1, 1, 1]
    if mode == "abacus_fallback":
        assert res.report.check_errors and res.report.check_errors[0].startswith("[ERROR  ] row 77")


def test_a_roll_back_is_dreamplaces_early_stop_not_a_failure(standin, monkeypatch, tmp_path, caplog):
    """`possible DIVERGENCE detected, roll back ...`: DREAMPlace restored its best iterate and went on to
    legalization and detailed placement. The run succeeds; the adapter warns and the cell-placement stage
    hands the user a warning (what a stage repairs or works around, the user sees)."""
    from flow.stages.placers import PLACERS

    d = tiny_design(tmp_path)
    monkeypatch.setenv("DREAMPLACE_STANDIN_MODE", "diverge")
    with caplog.at_level("WARNING", logger="flow.dreamplace"):
        res = run(d, tmp_path)
    assert res.report.ok and res.report.rolled_back and not res.report.diverged
    assert any("Divergence detected" in n for n in res.report.notes)
    assert any("rolled back to its best iterate" in r.getMessage() for r in caplog.records)
    _, _, info = PLACERS["dreamplace"](d, d.placement, mixed=False, seed=0, device="cpu", work_dir=tmp_path / "st",
                                       placer_params={}, timeout=120)
    assert info["dreamplace_rolled_back"] and "rolled back to its best iterate" in info["warnings"][0]


def test_gpu_on_a_cpu_only_build(standin, tmp_path):
    with pytest.raises(ExternalToolError, match="exited with status 1 .*no CUDA: run with --device cpu"):
        run(tiny_design(tmp_path), tmp_path, device="cuda")


def test_design_name_and_result_path(tmp_path):
    """Params.design_name: the .aux base name with every `.aux`/`.AUX` removed; the result lies in
    <result_dir>/<name>/<name>.gp.pl."""
    assert design_name("/a/b/adaptec1.aux") == "adaptec1" and design_name("x/IBM01.AUX") == "IBM01"
    assert design_name("d/my.aux.copy.aux") == "my.copy"
    assert result_path("/r", "/in/ibm01.aux") == Path("/r/ibm01/ibm01.gp.pl")


def test_mixed_size_run(standin, tmp_path):
    """Macros movable (the dreamplace-mixed method): they come back in orientation N; overlapping
    movable macros make the run fail through the log's macro-overlap lines."""
    d = tiny_design(tmp_path)
    res = run(d, tmp_path, fixed=d.fixed)
    m = np.flatnonzero(d.macro_mask)
    assert (res.placement.orient[m] == ORIENT_CODE["N"]).all()
    ibm = read_design(bench_aux("iccad04/ibm01/ibm01.aux"))  # its own .pl stacks macros on each other
    with pytest.raises(ExternalToolError, match="macro overlap"):
        run(ibm, tmp_path / "ibm", fixed=ibm.fixed)


def test_movable_nan_positions_are_written_as_numbers(standin, tmp_path):
    d = tiny_design(tmp_path)
    p = d.placement.copy()
    cells = np.flatnonzero(~(d.fixed | d.macro_mask))
    p.x[cells[:5]] = np.nan
    res = run_dreamplace(d, p, fixed=d.fixed | d.macro_mask, work_dir=tmp_path / "dp", seed=0, device="cpu",
                         timeout=60.0)
    assert np.isfinite(res.placement.x).all()


def test_timeout_kills_the_run(standin, monkeypatch, tmp_path):
    d = tiny_design(tmp_path)
    monkeypatch.setenv("DREAMPLACE_STANDIN_MODE", "hang")
    t = time.perf_counter()
    with pytest.raises(ExternalToolError, match="timed out after 2 s"):
        run(d, tmp_path, timeout=2.0)
    assert time.perf_counter() - t < 15


def test_params_ispd2005_settings_and_bins():
    p = render_params(aux_input="a.aux", result_dir="r", gpu=1, num_threads=4, seed=0, num_bins=512)
    expect = {"target_density": 1.0, "stop_overflow": 0.07, "detailed_place_flag": 1, "legalize_flag": 1,
              "deterministic_flag": 1, "density_weight": 8e-5, "gamma": 4.0, "random_seed": 1000, "gpu": 1,
              "scale_factor": 1.0, "ignore_net_degree": 100, "gp_noise_ratio": 0.025, "enable_fillers": 1,
              "global_place_flag": 1, "random_center_init_flag": 1, "dtype": "float32", "num_threads": 4}
    assert {k: p[k] for k in expect} == expect
    (stage,) = p["global_place_stages"]
    assert stage["iteration"] == 1000 and stage["learning_rate"] == 0.01
    assert stage["wirelength"] == "weighted_average" and stage["optimizer"] == "nesterov"
    assert bins_for("adaptec1", 211447) == 512 and bins_for("bigblue1", 278164) == 512
    assert bins_for("adaptec2", 255023) == 1024 and bins_for("bigblue4", 2177353) == 2048
    assert bins_for("ibm01", 12752) == 256 and bins_for("x", 300_000) == 512
    # a generated 1M-cell design (1,000,060 nodes) gets 1024, not 2048 (checked: 10 % lower HPWL, 18 % less CPU)
    assert bins_for("g1m", 1_000_060) == 1024 and bins_for("x", 2**21 + 1) == 2048
    assert bins_for("x", 900_000) == 1024 and bins_for("x", 2_000_000) == 1024
    assert UPSTREAM_COMMIT == "37214b40fe38"


def test_overrides():
    p = render_params(aux_input="a.aux", result_dir="r", gpu=0, num_threads=1, seed=0, num_bins=256)
    q = apply_overrides(p, {"stop_overflow": 0.1, "num_bins_x": 128, "routability_opt_flag": 0})
    assert q["stop_overflow"] == 0.1 and q["global_place_stages"][0]["num_bins_x"] == 128
    assert p["stop_overflow"] == 0.07  # the input is not modified
    with pytest.raises(FlowError, match="unknown DREAMPlace parameter.*'no_such_key'"):
        apply_overrides(p, {"no_such_key": 1})
    with pytest.raises(FlowError, match="set by the adapter"):
        apply_overrides(p, {"result_dir": "elsewhere"})
    with pytest.raises(FlowError, match="set by the adapter"):
        apply_overrides(p, {"def_input": "x.def"})  # would make DREAMPlace write .gp.def
    # Params METHODS: a key of that name would replace the method and crash Placer.py
    with pytest.raises(FlowError, match="unknown DREAMPlace parameter.*'solution_file_suffix'"):
        apply_overrides(p, {"solution_file_suffix": "pl"})
    with pytest.raises(FlowError, match="legalize_flag cannot be turned off"):
        apply_overrides(p, {"legalize_flag": 0})
    with pytest.raises(FlowError, match=r"global_place_stages\[0\] lacks learning_rate"):
        apply_overrides(p, {"global_place_stages": [{"iteration": 10, "wirelength": "weighted_average",
                                                     "optimizer": "nesterov"}]})
    keys = known_keys()
    assert {"macro_halo_x", "two_stage_density_scaler", "use_bb", "max_net_weight", "timing_opt_flag"} <= keys
    assert "placedb_binary_input" not in keys and "design_name" not in keys


def test_parse_log_real_lines():
    """Lines in DREAMPlace 4.x's own formats (EvalMetrics.__str__, BasicPlace/NonLinearPlace logging, the C++
    Msg.cpp prefixes `[ERROR  ] `/`[WARNING] `)."""
    text = "\n".join([
        "[INFO   ] DREAMPlace - parameters = {'legalize_flag': 1, 'macro_place_flag': 0, 'stop_overflow': 0.07}",
        "[INFO   ] DREAMPlace - iteration    0, (   0,  0,  0), Obj 1.234567E+07, DensityWeight 8.000000E-05, "
        "wHPWL 1.234567E+07, Overflow 9.000000E-01, MaxDensity 1.234E+01, gamma 8.000000E+01, time 1.234ms",
        "[INFO   ] DREAMPlace - Start legalization",
        "[WARNING] macro 32255 (1120, 1136, 1500, 1400) var 3 overlaps with macro 32263 (1400, 1200, 1600, 1500) "
        "var 7, fixed: 0",
        "[ERROR  ] DREAMPlace - legality check failed in abacus legalization, return legal results after greedy "
        "legalization.",
        "[INFO   ] DREAMPlace - legalization takes 0.512 seconds",
        "[INFO   ] DREAMPlace - iteration  812, wHPWL 2.252150E+06, time 0.512ms",
        "[ERROR  ] row 77 (1232, 1248), overlap node 16589 (1225, 1232, 1240, 1248) with node 21745 (1238, 1232, "
        "1250, 1248) site (1238, 1250), gap 2",  # a C++ line of the discarded Abacus check, flushed late
        "[INFO   ] DREAMPlace - Start ABCDPlace for refinement",
        "[INFO   ] DREAMPlace - ABCDPlace input legal flag = 1",
        "[INFO   ] DREAMPlace - K-Reorder legal flag = 1",
        "[INFO   ] DREAMPlace - detailed placement takes 1.5 seconds",
        "[INFO   ] DREAMPlace - iteration  813, wHPWL 2.252148E+06, time 0.512ms",
    ])
    rep = parse_log(text)
    assert rep.ok and rep.whpwl == 2252148.0 and rep.overflow == 0.9 and rep.iterations == 814
    assert rep.legalized and rep.detailed and rep.legal_flags == [("ABCDPlace input", 1), ("K-Reorder", 1)]
    assert len(rep.notes) == 2 and len(rep.check_errors) == 1
    bad = parse_log("\n".join([
        "[ERROR  ] macro 32255 (1, 2, 3, 4) var 3 overlaps with macro 32263 (1, 2, 3, 4) var 7, fixed: 0",
        "[ERROR  ] Macro legality check FAILED",
        "[ERROR  ] DREAMPlace - legality check failed in greedy legalization, return illegal results after "
        "greedy legalization.",
        "[INFO   ] DREAMPlace - ABCDPlace input legal flag = 0",
    ]))
    assert bad.illegal_kinds == ["macro overlap", "macro legalization failed", "greedy legalization failed",
                                 "legal flag 0"]
    nan = parse_log("[INFO   ] DREAMPlace - iteration   12, (  12,  0,  0), Obj NAN, DensityWeight 1.0E-04, "
                    "wHPWL NAN, Overflow NAN, MaxDensity NAN, gamma 8.0E+01, time 1.0ms\n"
                    "[ERROR  ] DREAMPlace - possible DIVERGENCE detected, roll back to the best position recorded")
    assert len(nan.diverged) == 2 and len(nan.rolled_back) == 1
    assert parse_log("[INFO   ] DREAMPlace - Start legalization").legalized
    assert not parse_log("[INFO   ] DREAMPlace - Start ABCDPlace for refinement").legalized
    fatal = parse_log("[ASSERT ] x.cpp:1: f: Assertion `a' failed\n[ERROR  ] unable to open r/d/d.gp.pl for write")
    assert len(fatal.fatal) == 2 and fatal.ok


def test_read_back_rejects_broken_results(tmp_path):
    """DREAMPlace's writer lists every node with integer coordinates: a movable node missing, or at
    -2147483648 (a NaN cast to int), is a broken result, not a placement."""
    from flow.dreamplace.adapter import _read_back

    d = tiny_design(tmp_path)
    fixed = d.fixed | d.macro_mask
    lines = ["UCLA pl 1.0", ""] + [f"{n} {int(x)} {int(y)} : N" for n, x, y in
                                   zip(d.node_names, np.nan_to_num(d.placement.x), np.nan_to_num(d.placement.y),
                                       strict=True)]
    good = tmp_path / "good.gp.pl"
    good.write_text("\n".join(lines) + "\n")
    assert np.isfinite(_read_back(d, d.placement, fixed, good, good, "").x).all()
    short = tmp_path / "short.gp.pl"
    short.write_text("\n".join(lines[:-10]) + "\n")
    with pytest.raises(ExternalToolError, match="lacks .* movable node"):
        _read_back(d, d.placement, fixed, short, short, "")
    wild = tmp_path / "wild.gp.pl"
    wild.write_text("\n".join([*lines[:2], f"{d.node_names[0]} -2147483648 -2147483648 : N", *lines[3:]]) + "\n")
    with pytest.raises(ExternalToolError, match="outside the rows.*-2147483648"):
        _read_back(d, d.placement, fixed, wild, wild, "")


@pytest.mark.parametrize("mode,ok", [("early_stop_seed0", True), ("early_stop", False)])
def test_an_unconverged_global_placement_is_retried_then_fails(standin, monkeypatch, tmp_path, mode, ok):
    """DREAMPlace's silent early stop (ibm06: overflow 0.967 at iteration 116): the flow reads the last
    overflow, warns, retries once from another seed at DREAMPlace's own default stop overflow (0.1), and
    fails the seed when the retry stops too."""
    import json

    from flow.errors import PlacementError
    from flow.stages.placers import RETRY_SEED, place_cells

    monkeypatch.setenv("DREAMPLACE_STANDIN_MODE", mode)
    d = tiny_design(tmp_path)
    kw = {"seed": 0, "device": "cpu", "work_dir": tmp_path / "place", "placer_params": {}, "timeout": 60.0}
    if ok:
        _, _, info = place_cells(d, d.placement, placer="dreamplace", **kw)
        assert info["gp_converged"] is True and "0.967" in info["gp_retried"]
        assert any(f"retried from seed {RETRY_SEED} with {{'stop_overflow': 0.1}}" in w for w in info["warnings"])
        assert info["gp_overflow"] < 0.2
        assert json.loads((tmp_path / "place-retry" / "params.json").read_text())["stop_overflow"] == 0.1
        assert json.loads((tmp_path / "place" / "params.json").read_text())["stop_overflow"] == 0.07
    else:
        with pytest.raises(PlacementError, match=r"ended at overflow 0.967, far above .* the retry from seed"):
            place_cells(d, d.placement, placer="dreamplace", **kw)
