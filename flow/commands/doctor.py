"""`flow doctor`: which placer `--placer auto` takes and why, DREAMPlace's version and interpreter, and a
tiny generated design placed through it to prove it works."""

from __future__ import annotations

import json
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


def probe_run(root: Path) -> dict:
    """Place a 300-cell generated design with DREAMPlace (macros fixed); legality and HPWL."""
    from flow.dreamplace import run_dreamplace
    from flow.generate import generate_design
    from flow.metrics import hpwl
    from flow.metrics.legality import check_legality

    d, _ = generate_design(cells=300, macros=3, pads=12, seed=0, name="doctor")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="flow-doctor-") as tmp:
        res = run_dreamplace(d, d.placement, fixed=d.fixed | d.macro_mask, work_dir=Path(tmp), seed=0,
                             device="cpu", timeout=600, root=root)
        rep = check_legality(d, res.placement)
        return {"hpwl": hpwl(d, res.placement), "legal": bool(rep.legal), "seconds": round(time.perf_counter() - t0, 2)}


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
    verdict = "works" if r["legal"] else "FAILED: illegal result"
    click.echo(f"  tiny design (300 cells, 3 macros fixed): HPWL {r['hpwl']:.6g}, legal {r['legal']}, "
               f"{r['seconds']} s -> {verdict}")
    if not r["legal"]:
        raise SystemExit(1)
