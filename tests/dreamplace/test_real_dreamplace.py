"""Against the real DREAMPlace (third_party/dreamplace/install or $DREAMPLACE_ROOT): skipped, with the
reason, where none is installed. Build one with third_party/dreamplace/build.sh --src DIR."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from flow.dreamplace import find_dreamplace, parse_log, run_dreamplace
from flow.errors import ExternalToolError
from tests.conftest import REFERENCE
from tests.flow.test_cli import flow_cmd

ROOT = find_dreamplace()
pytestmark = pytest.mark.skipif(ROOT is None, reason="the real DREAMPlace is not installed "
                                "(third_party/dreamplace/build.sh --src DIR, or DREAMPLACE_ROOT)")


def _reference(design: str, run: str) -> float:
    with open(REFERENCE / "dreamplace-iccad04" / "reference.csv") as f:
        return next(float(r["hpwl_exact"]) for r in csv.DictReader(f) if r["design"] == design and r["run"] == run)


def test_fixed_macros_ibm01_matches_the_reference(ibm01, tmp_path):
    """Cells around DREAMPlace's own ibm01 macros: legal, macros untouched, HPWL within 1% of the reference
    run; the adapter's log parser reads the real log."""
    from flow.methods.registry import get_method
    from flow.metrics import hpwl
    from flow.metrics.legality import check_legality

    macros_pl = REFERENCE / "dreamplace-iccad04" / "ibm01.macros.pl"  # macros only: the pl: method reads it
    start = get_method(f"pl:{macros_pl}").sample(ibm01, seed=0, device="cpu", work_dir=tmp_path,
                                                 options={}).placement
    mac = ibm01.macro_mask
    res = run_dreamplace(ibm01, start, fixed=ibm01.fixed | mac, work_dir=tmp_path, seed=1, device="cpu", timeout=900)
    assert np.array_equal(res.placement.x[mac], start.x[mac]) and np.array_equal(res.placement.y[mac], start.y[mac])
    assert check_legality(ibm01, res.placement).legal
    assert hpwl(ibm01, res.placement) == pytest.approx(_reference("ibm01", "fixed_macros"), rel=0.01)
    rep = parse_log(res.log_path.read_text())
    assert rep.ok and rep.iterations > 100 and rep.legalized and rep.detailed
    assert rep.whpwl == pytest.approx(res.whpwl)


@pytest.fixture(scope="module")
def gen_aux(tmp_path_factory):
    from flow.generate import generate_design, write_generated

    d, ref = generate_design(cells=1500, macros=8, pads=30, seed=3, name="tiny")
    return write_generated(tmp_path_factory.mktemp("gen"), d, ref)


def test_mixed_size_through_the_flow(gen_aux, tmp_path):
    r = flow_cmd("run", str(gen_aux), "--method", "dreamplace-mixed", "--placer", "dreamplace", "--seeds", "1",
                 "--no-plots", "--device", "cpu", "--out", "runs", "-q", cwd=tmp_path, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    m = json.loads(next((tmp_path / "runs").rglob("metrics.json")).read_text())
    assert m["legal"] is True and m["placer"] == "dreamplace"


def test_a_blocking_macro_fails_the_seed_with_the_log_line(tmp_path):
    """A fixed macro across every row leaves no room for the cells: the run fails, naming DREAMPlace's line."""
    from flow.generate import generate_design

    d, _ = generate_design(cells=200, macros=1, pads=8, seed=3, name="blocked")
    m = np.flatnonzero(d.macro_mask)[0]
    xl, yl, xh, yh = d.core
    d.width[m], d.height[m] = xh - xl, yh - yl
    p = d.placement.copy()
    p.x[m], p.y[m] = xl, yl
    with pytest.raises(ExternalToolError) as err:
        run_dreamplace(d, p, fixed=d.fixed | d.macro_mask, work_dir=tmp_path, seed=0, device="cpu", timeout=600)
    assert "log" in str(err.value).lower()
