"""`flow table`: collect metrics.json, sample std (ddof=1), CSV / Markdown / LaTeX, the paper's figures."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from flow.stages.dispatch import run_tasks
from flow.stages.runner import RunConfig, resolve
from flow.tables import collect, paper_table, render_markdown, summarize, table_exponent, write_tables


def test_paper_reference_packaged():
    p = paper_table()
    row = p[(p.design == "adaptec1") & (p.method == "MacroDiff+")].iloc[0]
    assert row["mean"] == 69.1 and row["best"] == 68.1
    assert p[(p.design == "bigblue2") & (p.method == "MaskPlace")]["timeout"].all()


def test_collect_summarize_render(gen_aux, ref_pl, trivial_placer, tmp_path):
    cfg = resolve(RunConfig(method=f"pl:{ref_pl}", seeds=3, placer=trivial_placer, device="cpu",
                            out=tmp_path / "runs", plots=False))
    res = run_tasks([(str(gen_aux), cfg, s) for s in cfg.seed_list()])
    assert all(r.status == "ok" for r in res)
    # make the seeds differ so that the statistics mean something, and fail one
    hp = [100.0, 110.0, 130.0]
    for r, h in zip(res, hp, strict=True):
        m = json.loads((r.folder / "metrics.json").read_text())
        m["hpwl"] = h
        (r.folder / "metrics.json").write_text(json.dumps(m))
    per_seed = collect(cfg.out, ["tiny", "adaptec1"], [cfg.method], [0, 1, 2, 3])
    s = summarize(per_seed)
    row = s[s.design == "tiny"].iloc[0]
    assert row["n"] == 3 and row["missing"] == 1 and row["failures"] == 0 and row["placer"] == "trivial"
    assert np.isclose(row["std"], np.std(hp, ddof=1)) and row["std_ddof"] == 1
    assert row["mean"] == np.mean(hp) and row["best"] == 100 and row["worst"] == 130 and row["median"] == 110
    assert row["ratio_to_best"] == 1.0 and not np.isnan(row["time_place_mean"])
    paths = write_tables(s, per_seed, tmp_path / "t" / "table.csv")
    csv = pd.read_csv(paths["csv"])
    for c in "design method n mean std best worst median failures placer std_ddof".split():
        assert c in csv.columns
    md = paths["md"].read_text()
    assert "ddof=1" in md and "MacroDiff+ (paper)" in md and "69.10 ± 1.00 (68.10)" in md
    assert "0.00 ± 0.00 (0.00)" in md  # ours, x1e6
    small = s[s.design == "tiny"]  # no paper figures: a unit that keeps the digits
    assert table_exponent(small, with_paper=False) == 0
    md_small = render_markdown(small)
    assert "HPWL x1e0" in md_small and "113.33 ± 15.28 (100.00)" in md_small
    tex = paths["tex"].read_text()
    assert r"\begin{tabular}" in tex and r"$\pm$" in tex and "ddof=1" in tex
