"""`flow report`: the HTML report of a small real run (a generated design named like a paper design, so the
paper's figures appear beside; `initial` with pictures, `random` without, a `pl:` file that fails), read back
for its content and opened in headless Chromium: not blank, no console errors, every picture decoded."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flow.bookshelf import read_design, read_placement
from flow.generate import generate_design, write_generated
from flow.methods.registry import register
from flow.metrics import hpwl
from flow.report import build_report
from flow.stages.dispatch import run_tasks
from flow.stages.manifest import sha256_file
from flow.stages.runner import RunConfig, resolve
from flow.tables import build_table

# machinery, not quality (a GP cut this short has not converged: gp_fail_overflow 1 keeps the seed)
FAST = {"max_iterations": 30, "min_iterations": 10, "detailed": False, "gp_fail_overflow": 1.0}
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
NO_CHROMIUM = "no Chromium binary on PATH (Debian: apt-get install -y chromium; README, section Report)"
# injected into a copy of the report: records script errors and pictures that did not decode into the DOM
CHECKER = """<script>window.__errors = [];
window.addEventListener("error", e => window.__errors.push(String(e.message || (e.target && e.target.tagName))), true);
window.addEventListener("load", () => {
  const broken = [...document.images].filter(i => !i.complete || i.naturalWidth === 0).length;
  document.body.setAttribute("data-check",
    JSON.stringify({images: document.images.length, broken: broken, errors: window.__errors}));
});</script>"""


@pytest.fixture(scope="module")
def table_dir(tmp_path_factory) -> Path:
    """root/{design,runs,table.csv}: `flow table`'s layout, as `flow demo` writes it."""
    root = tmp_path_factory.mktemp("report")
    d, ref = generate_design(cells=400, macros=6, pads=20, seed=5, name="adaptec1")
    aux = write_generated(root / "design", d, ref)
    empty = root / "empty.pl"
    empty.write_text("UCLA pl 1.0\n\n")  # places no macro: the seed fails in sample
    cfg = RunConfig(method="initial", seeds=2, placer="builtin", device="cpu", out=root / "runs",
                    placer_params=FAST)
    no_plots = resolve(replace(cfg, method="random", plots=False))
    run_tasks([(str(aux), no_plots, s) for s in (0, 1)])
    build_table([str(aux)], ["initial", "random", f"pl:{empty}"], replace(cfg, seeds=2), root / "table.csv",
                progress=False)
    return root


@pytest.fixture(scope="module")
def report(table_dir) -> Path:
    out = table_dir.parent / "out" / "report.html"
    rep = build_report(table_dir, out)
    assert rep.seeds == 6 and rep.path == out and not (out.parent / "report_files").exists()
    return out


def test_report_content(table_dir, report):
    html = report.read_text()
    # self-contained: no external asset, every picture a data URI
    srcs = re.findall(r'<img src="([^"]*)"', html)
    assert len(srcs) >= 9 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert not re.search(r"<link|<script|src=\"http|url\(", html)
    # the table as table.md has it, with the paper's Table 1 beside (adaptec1)
    assert "MacroDiff+ (paper)" in html and "69.10 ± 1.00 (68.10)" in html and "HPWL ×1e6" in html
    # the sample stage's HPWL of initial's best seed, exact from its .pl
    design = read_design(table_dir / "design" / "adaptec1.aux")
    seeds = [json.loads((table_dir / "runs/adaptec1/initial" / f"seed{s}/metrics.json").read_text()) for s in (0, 1)]
    best = min(range(2), key=lambda s: seeds[s]["hpwl"])
    pl = table_dir / "runs/adaptec1/initial" / f"seed{best}" / "01-sample.pl"
    assert f"<b>1. sample</b>: HPWL {hpwl(design, read_placement(pl, design)):,.0f}" in html
    assert f"initial: adaptec1 seed {best}" in html
    # the per-method table has the congestion beside the HPWL: initial's top-10 % ACE, mean ± std of its seeds
    ace = [s["congestion"]["ace_10"] for s in seeds]
    assert "top-10 % ACE</th>" in html and f"<td>{np.mean(ace):.4f} ± {np.std(ace, ddof=1):.4f}</td>" in html
    # random ran without pictures: the report drew them from its placement files
    assert "drawn by the report from the seed's placement" in html
    # the failure with its reason, versions and input hashes
    failed = json.loads((table_dir / "runs/adaptec1/pl-empty/seed0/metrics.json").read_text())
    assert failed["status"] == "failed" and failed["reason"] in html.replace("&#39;", "'").replace("&#34;", '"')
    assert "Failures</a> (2)" in html and f"<td class=\"left mono\">{np.__version__}</td>" in html
    assert sha256_file(table_dir / "design" / "adaptec1.nodes") in html


def test_report_images_beside_cli(table_dir, tmp_path):
    from click.testing import CliRunner

    from flow.cli import cli

    out = tmp_path / "r.html"
    r = CliRunner().invoke(cli, ["report", str(table_dir / "table.csv"), "-o", str(out), "--images-beside"])
    assert r.exit_code == 0, r.output
    assert "pictures beside it" in r.output
    srcs = re.findall(r'<img src="([^"]*)"', out.read_text())
    assert srcs and all(s.startswith("r_files/") and (tmp_path / s).is_file() for s in srcs)
    help_text = CliRunner().invoke(cli, ["report", "--help"]).output
    assert "base64 data URI" in help_text and "--images-beside" in help_text


def _chromium(*args: str, profile: Path) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_report_in_chromium(report, tmp_path):
    import matplotlib.image as mpimg

    out = report
    shot = tmp_path / "shot.png"
    r = _chromium(f"--screenshot={shot}", "--window-size=1280,2400", out.as_uri(), profile=tmp_path / "p1")
    assert shot.is_file(), r.stderr[-2000:]
    console = [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln or "Uncaught" in ln]
    assert not console, console
    px = mpimg.imread(shot)[..., :3]
    assert px.shape[:2] == (2400, 1280)
    assert px.std() > 0.1 and (px.min(axis=2) < 0.9).mean() > 0.05  # text, tables and pictures, not a blank page
    checked = tmp_path / "checked.html"
    checked.write_text(out.read_text().replace("<head>", "<head>" + CHECKER, 1))
    dom = _chromium("--dump-dom", checked.as_uri(), profile=tmp_path / "p2").stdout
    m = re.search(r'data-check="([^"]*)"', dom)
    assert m, dom[:500]
    check = json.loads(m.group(1).replace("&quot;", '"'))
    assert check["errors"] == [] and check["broken"] == 0 and check["images"] >= 9


class _GifMacroDiff:
    """MacroDiff+ (the shipped checkpoint, 3 DDIM steps, no guidance) recording its denoising GIF, as a
    plug-in method: the flow's RunConfig passes no `gif` option."""

    def __init__(self) -> None:
        from macrodiff.method import MacroDiffMethod

        self.inner = MacroDiffMethod()
        self.input_files = self.inner.input_files

    def sample(self, design, *, seed, device, work_dir, options):
        opts = {**options, "gif": True, "steps": 3, "guidance": "none"}
        return self.inner.sample(design, seed=seed, device=device, work_dir=work_dir, options=opts)


def test_report_gif_from_runs_folder(gen_aux, tmp_path):
    pytest.importorskip("torch")
    register("macrodiff-gif-test", _GifMacroDiff, "MacroDiff+ recording its denoising GIF (test plug-in)")
    cfg = resolve(RunConfig(method="macrodiff-gif-test", placer="builtin", device="cpu", out=tmp_path / "runs",
                            placer_params=FAST, plots=False))
    (res,) = run_tasks([(str(gen_aux), cfg, 0)])
    assert res.status == "ok", res.reason
    gif = Path(json.loads((res.folder / "01-sample.json").read_text())["report"]["gif"])
    out = tmp_path / "r.html"
    rep = build_report(tmp_path / "runs" / "tiny", out, hints=[gen_aux])  # one design folder of a runs folder
    html = out.read_text()
    assert rep.seeds == 1 and "MacroDiff+ denoising" in html and "macrodiff-gif-test</b> on tiny, seed 0" in html
    assert f'src="data:image/gif;base64,{base64.b64encode(gif.read_bytes()).decode()}"' in html


def test_report_source_errors(table_dir, tmp_path):
    from flow.errors import FlowError

    with pytest.raises(FlowError, match="neither a runs folder"):
        build_report(tmp_path, tmp_path / "r.html")
    lone = tmp_path / "t" / "table.csv"  # a table copied away from its runs
    lone.parent.mkdir()
    lone.write_text((table_dir / "table.csv").read_text())
    with pytest.raises(FlowError, match="cannot find its runs folder"):
        build_report(lone, tmp_path / "r.html")
    rep = build_report(lone, tmp_path / "r.html", runs=table_dir / "runs")  # --runs; no table.seeds.csv beside
    assert rep.seeds == 6  # the table's design x method rows, the seeds found in their folders


# injected into a copy of the report: every congestion map's load state and size as Chromium has it
CONGESTION_CHECK = """<script>window.addEventListener("load", () => {
  const maps = [...document.images].filter(i => i.alt.startsWith("RUDY congestion")).map(i => ({
    alt: i.alt, src: i.getAttribute("src"), complete: i.complete, nw: i.naturalWidth, nh: i.naturalHeight,
    w: Math.round(i.getBoundingClientRect().width), h: Math.round(i.getBoundingClientRect().height)}));
  document.body.setAttribute("data-congestion", JSON.stringify(maps));
});</script>"""
# appended to the body of another copy: the first congestion map alone, at its own size, for a screenshot
CONGESTION_ALONE = """<script>const img = [...document.images].find(i => i.alt.startsWith("RUDY congestion"));
document.querySelectorAll("style").forEach(s => s.remove());
img.style.cssText = "display:block;width:auto;height:auto;margin:0";
document.body.style.margin = "0";
document.body.replaceChildren(img);</script>"""


@pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
def test_report_congestion_maps_in_chromium(table_dir, tmp_path):
    """The final cards' RUDY congestion maps (one per method with a successful seed: initial, random), written
    beside the report: Chromium loads each at the PNG's own size, and renders the first as the PNG has it."""
    from PIL import Image

    out = tmp_path / "r.html"
    build_report(table_dir, out, images_beside=True)
    best = {m: min((0, 1), key=lambda s: json.loads(
        (table_dir / f"runs/adaptec1/{m}/seed{s}/metrics.json").read_text())["hpwl"]) for m in ("initial", "random")}
    want = {f"RUDY congestion of adaptec1 by {m} seed {s}": f"adaptec1-{m}-seed{s}-congestion.png"
            for m, s in best.items()}
    checked = tmp_path / "checked.html"
    checked.write_text(out.read_text().replace("<head>", "<head>" + CONGESTION_CHECK, 1))
    dom = _chromium("--dump-dom", checked.as_uri(), profile=tmp_path / "p1").stdout
    m = re.search(r'data-congestion="([^"]*)"', dom)
    assert m, dom[:500]
    maps = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert {c["alt"]: c["src"].split("-", 1)[1] for c in maps} == want  # r_files/NNN-<name>.png, nothing else
    sizes = {}
    for c in maps:
        png = tmp_path / c["src"]
        with Image.open(png) as im:
            im.verify()  # a whole PNG
        with Image.open(png) as im:
            sizes[c["src"]] = im.size
            px = np.asarray(im.convert("RGB"), dtype=float) / 255
        assert px.std() > 0.1 and len(np.unique(px.reshape(-1, 3), axis=0)) > 50  # a colour map, not a blank
        assert c["complete"] and (c["nw"], c["nh"]) == im.size and c["w"] > 100 and c["h"] > 100, c
    alone = tmp_path / "alone.html"
    alone.write_text(out.read_text().replace("</body>", CONGESTION_ALONE + "</body>", 1))
    first = maps[0]["src"]
    shot = tmp_path / "shot.png"
    w, h = sizes[first]
    r = _chromium(f"--screenshot={shot}", f"--window-size={w},{h}", "--force-color-profile=srgb", alone.as_uri(),
                  profile=tmp_path / "p2")
    assert shot.is_file(), r.stderr[-2000:]
    with Image.open(shot) as s, Image.open(tmp_path / first) as ref:
        got, exp = (np.asarray(i.convert("RGB"), dtype=float) / 255 for i in (s, ref))
    assert got.shape == exp.shape and got.std() > 0.1  # not blank
    assert np.abs(got - exp).mean() < 0.02, np.abs(got - exp).mean()  # the map as drawn, pixel for pixel
