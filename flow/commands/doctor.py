"""`flow doctor`: which placer `--placer auto` takes and why, DREAMPlace's version and interpreter, and a
tiny generated design placed through it to prove it works."""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import click

PROBE = ("import sys, json, torch; print(json.dumps({'python': sys.version.split()[0], 'torch': torch.__version__, "
         "'cuda': bool(torch.cuda.is_available()), 'cuda_build': torch.version.cuda}))")


def interpreter_facts(python: str) -> dict:
    """Python and torch of the interpreter DREAMPlace runs under (``DREAMPLACE_PYTHON`` or this one)."""
    try:
        out = subprocess.run([python, "-c", PROBE], capture_output=True, text=True, timeout=120, check=False)
    except OSError as exc:
        return {"error": f"cannot run {python}: {exc}"}
    if out.returncode != 0:
        return {"error": (out.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(out.stdout)


def build_info(root: Path) -> dict:
    f = root / "BUILD_INFO"
    if not f.is_file():
        return {}
    return dict(line.split(" ", 1) for line in f.read_text().splitlines() if " " in line)


PROBE_PARAMS = {"num_bins_x": 32, "num_bins_y": 32}  # a 150x150 core: 256 bins (the IBM setting) only cost time


def probe_design():
    """The doctor's tiny design: 300 generated cells around 3 macros fixed at the generator's hidden legal
    reference positions (its own .pl leaves the macros where methods start from: overlapping)."""
    from flow.generate import generate_design

    d, ref = generate_design(cells=300, macros=3, pads=12, seed=0, name="doctor")
    return d.with_placement(ref)


def probe_run(root: Path) -> dict:
    """Place the tiny design with DREAMPlace (macros fixed); legality, HPWL, seconds. The work folder is
    kept (and named) when the result is not legal."""
    from flow.dreamplace import run_dreamplace
    from flow.errors import ExternalToolError
    from flow.metrics import hpwl
    from flow.metrics.legality import check_legality

    d = probe_design()
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="flow-doctor-"))
    try:
        res = run_dreamplace(d, d.placement, fixed=d.fixed | d.macro_mask, work_dir=tmp, seed=0, device="cpu",
                             timeout=600, root=root, overrides=PROBE_PARAMS)
    except ExternalToolError as exc:
        return {"legal": False, "error": str(exc), "work_dir": str(tmp)}
    rep = check_legality(d, res.placement)
    out = {"hpwl": hpwl(d, res.placement), "legal": bool(rep.legal), "seconds": round(time.perf_counter() - t0, 2)}
    if rep.legal:
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        out.update(violations=rep.found(), work_dir=str(tmp))
    return out


@click.command()
@click.option("--no-run", is_flag=True, help="Only report; do not place the tiny test design.")
def doctor(no_run: bool) -> None:
    """Say which placer `--placer auto` takes and why; check DREAMPlace end to end on a tiny design."""
    from flow.dreamplace import UPSTREAM_COMMIT, dreamplace_version, find_dreamplace
    from flow.dreamplace.adapter import _python
    from flow.errors import FlowError
    from flow.stages.placers import resolve_placer

    placer, why = resolve_placer("auto")
    click.echo(f"--placer auto -> {placer} ({why})")
    root = find_dreamplace()
    if root is None:
        click.echo("DREAMPlace: not installed. Build it: third_party/dreamplace/build.sh --src DIR "
                   "(see third_party/dreamplace/README.md), or set DREAMPLACE_ROOT.")
        return
    info = build_info(root)
    click.echo(f"DREAMPlace: {root}")
    click.echo(f"  version {dreamplace_version(root)}; adapter targets upstream {UPSTREAM_COMMIT}"
               + (f"; built from {info.get('source')} ({info.get('built')})" if info else ""))
    py = _python()
    facts = interpreter_facts(py)
    if "error" in facts:
        raise FlowError(f"DREAMPlace's interpreter {py} does not work: {facts['error']}")
    click.echo(f"  interpreter {py}: Python {facts['python']}, torch {facts['torch']}, "
               f"CUDA {'available' if facts['cuda'] else 'not available'}"
               f" (torch CUDA build: {facts['cuda_build'] or 'none'}; DREAMPlace build CUDA: "
               f"{'yes' if info.get('cuda') == '1' else 'no' if info else 'unknown'})")
    if no_run:
        return
    r = probe_run(root)
    if "error" in r:
        click.echo(f"  tiny design (300 cells, 3 macros fixed): FAILED: {r['error']} (work folder {r['work_dir']})")
        raise SystemExit(1)
    verdict = "works" if r["legal"] else f"FAILED: illegal result {r['violations']} (work folder {r['work_dir']})"
    click.echo(f"  tiny design (300 cells, 3 macros fixed): HPWL {r['hpwl']:.6g}, legal {r['legal']}, "
               f"{r['seconds']} s -> {verdict}")
    if not r["legal"]:
        raise SystemExit(1)
