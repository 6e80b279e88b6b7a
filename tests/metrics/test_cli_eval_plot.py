"""`flow eval` and `flow plot` on ICCAD04 ibm01 / ibm06 (click's CliRunner; one real subprocess for exit codes)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from flow.cli import cli
from flow.errors import FlowError
from tests.conftest import BENCH, REFERENCE, bench_aux

DP = REFERENCE / "dreamplace-iccad04"


def _pl(name: str):
    p = DP / f"{name}.final.pl"
    if not p.exists():
        pytest.skip(f"{p} not available")
    return p


def _run(*args):
    return CliRunner().invoke(cli, [*map(str, args), "--benchmarks", str(BENCH)], catch_exceptions=True)


def test_eval_json_ibm01(ibm01_aux):
    r = _run("eval", "ibm01", _pl("ibm01"), "--json", "--reference", ibm01_aux.with_suffix(".pl"), "--bins", 64)
    assert r.exit_code == 0, r.output
    m = json.loads(r.output)
    assert m["legal"] is True and not any(m["violations"].values())
    assert m["hpwl"] == pytest.approx(2247124.2, abs=0.1)
    assert m["density_bins"] == 64 and m["displacement_total"] > 0
    assert m["macro_hpwl"] < m["hpwl"]


def test_eval_text_illegal_exits_two_unless_no_fail():
    aux = bench_aux("iccad04/ibm06/ibm06.aux")
    r = _run("eval", "ibm06", _pl("ibm06"))
    assert r.exit_code == 2, r.output  # illegal: the report, then a non-zero exit scripts can rely on
    assert "legal                NO" in r.output and "macro_macro_overlaps 2" in r.output
    assert "a4398" in r.output
    assert _run("eval", "ibm06", _pl("ibm06"), "--no-fail").exit_code == 0
    proc = subprocess.run([sys.executable, "-m", "flow.cli", "eval", str(aux), str(_pl("ibm06"))],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "legal                NO" in proc.stdout


def test_eval_bad_input(ibm01_aux, tmp_path):
    r = _run("eval", "ibm01", tmp_path / "missing.pl")
    assert isinstance(r.exception, FlowError) and "missing.pl" in str(r.exception)
    text = _pl("ibm01").read_text()
    unknown = tmp_path / "unknown.pl"
    unknown.write_text(text + "zz_no_such_node 0 0 : N\n")
    r = _run("eval", "ibm01", unknown)
    assert isinstance(r.exception, FlowError) and "zz_no_such_node" in str(r.exception)
    short = tmp_path / "short.pl"
    short.write_text("\n".join(line for line in text.splitlines() if not line.startswith("a0\t")) + "\n")
    r = _run("eval", "ibm01", short)
    assert isinstance(r.exception, FlowError) and "'a0'" in str(r.exception)
    # the console entry point turns FlowError into a one-line message and exit code 1
    proc = subprocess.run([sys.executable, "-m", "flow.cli", "eval", str(ibm01_aux), str(tmp_path / "missing.pl")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "error:" in proc.stderr and "Traceback" not in proc.stderr


def test_eval_nan_small_pl(make_design, tmp_path):
    from flow.bookshelf import write_design

    nodes = [(f"c{i}", 4, 10, 4 * i, 0) for i in range(5)] + [("m0", 20, 20, 40, 10)]
    d = make_design(nodes, [(1.0, [("c0", 0, 0), ("m0", 0, 0)])])
    aux = write_design(d, tmp_path / "tiny")
    bad = tmp_path / "nan.pl"
    bad.write_text("UCLA pl 1.0\n" + "".join(f"c{i} {'nan' if i == 3 else 4 * i} 0 : N\n" for i in range(5))
                   + "m0 40 10 : N\n")
    r = CliRunner().invoke(cli, ["eval", str(aux), str(bad)])
    assert isinstance(r.exception, FlowError) and "nan" in str(r.exception)


def test_eval_nan_ibm01(tmp_path):
    bad = tmp_path / "nan.pl"
    bad.write_text(_pl("ibm01").read_text().replace("a0\t1468\t1072", "a0\tnan\t1072"))
    r = _run("eval", "ibm01", bad)
    if r.exception is not None and not isinstance(r.exception, FlowError):
        raise r.exception
    assert isinstance(r.exception, FlowError) and "nan" in str(r.exception)


def test_plot_ibm01(ibm01_aux, tmp_path):
    out = tmp_path / "pics" / "ibm01.png"
    r = _run("plot", "ibm01", _pl("ibm01"), "-o", out, "--flylines")
    assert r.exit_code == 0, r.output
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    assert [p.name for p in out.parent.iterdir()] == ["ibm01.png"]  # no temp file left behind


def test_plot_api_small(make_design, tmp_path):
    from flow.plot import plot_placement

    nodes = [(f"c{i}", 4, 10, 4 * i, 10 * (i % 4)) for i in range(20)]
    nodes += [("m0", 20, 20, 60, 0), ("m1", 10, 20, 80, 20, "N", True), ("p0", 1, 1, -3, 5, "N", True)]
    d = make_design(nodes, [(1.0, [("m0", 0, 0), ("m1", 1, 1), ("p0", 0, 0)])])
    out = plot_placement(d, None, tmp_path / "tiny.png", title="tiny", flylines=True)
    assert out.read_bytes()[:4] == b"\x89PNG"
