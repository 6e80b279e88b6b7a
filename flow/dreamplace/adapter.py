"""`run_dreamplace`: one DREAMPlace run in a subprocess, fenced by checks.

work_dir/
  input/<design>.{aux,nodes,nets,wts,pl,scl}   normalized Bookshelf (fixed objects /FIXED, movable N)
  params.json                                  the effective parameters
  dreamplace.log                               stdout+stderr of the run
  results/<design>/<design>.gp.pl              DREAMPlace's result (post legalization/detailed placement)
"""

from __future__ import annotations

import collections
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from flow.bookshelf import read_placement, write_design
from flow.bookshelf.text import atomic_write_text
from flow.design import ORIENT_CODE, Design, Placement
from flow.dreamplace.locate import dreamplace_version, find_dreamplace
from flow.dreamplace.log import LogReport, parse_log
from flow.dreamplace.params import apply_overrides, bins_for, default_threads, render_params
from flow.errors import BookshelfError, ExternalToolError, FlowError
from flow.metrics.hpwl import oriented_offsets

log = logging.getLogger(__name__)
TAIL_LINES = 40


@dataclass
class DreamPlaceResult:
    """A successful run: the placement read back (fixed nodes exactly as given, movable ones N)."""

    placement: Placement
    whpwl: float
    log_path: Path
    params_path: Path
    seconds: float
    version: str
    params: dict = field(default_factory=dict)
    report: LogReport | None = None


def _python() -> str:
    return os.environ.get("DREAMPLACE_PYTHON") or sys.executable


def write_input(design: Design, placement: Placement, fixed: np.ndarray, out_dir: Path) -> Path:
    """The normalized Bookshelf copy DREAMPlace reads: every node in `fixed` (and every terminal)
    written /FIXED, every node in orientation N. DREAMPlace ignores orientation, so a fixed node's
    orientation is baked in: its oriented footprint goes to `.nodes` and its pins' oriented offsets
    to `.nets` (same lower-left corner), and DREAMPlace sees the geometry the flow evaluates."""
    fixed = np.asarray(fixed, dtype=bool) | design.terminal
    p = placement.copy()
    turned = fixed & (p.orient != ORIENT_CODE["N"])
    d = design
    if turned.any():
        w, h = design.oriented_size(p.orient)
        pin_turned = turned[design.pin_node]
        ox, oy = oriented_offsets(design.pin_dx, design.pin_dy, p.orient[design.pin_node])
        d = replace(
            design,
            width=np.where(turned, w, design.width),
            height=np.where(turned, h, design.height),
            pin_dx=np.where(pin_turned, ox, design.pin_dx),
            pin_dy=np.where(pin_turned, oy, design.pin_dy),
            _kind=None,
            _index=None,
        )
    p.orient[:] = ORIENT_CODE["N"]
    p.fixed_flag = fixed.copy()
    lost = ~fixed & ~(np.isfinite(p.x) & np.isfinite(p.y))
    if lost.any():  # movable nodes without a position start at the core centre (DREAMPlace re-inits them)
        xl, yl, xh, yh = design.core
        p.x[lost], p.y[lost] = (xl + xh) / 2, (yl + yh) / 2
    out_dir.mkdir(parents=True, exist_ok=True)
    return write_design(d.with_placement(p), out_dir, name=design.name, placement=p, fixed=fixed)


def run_dreamplace(
    design: Design,
    placement: Placement,
    *,
    fixed: np.ndarray,
    work_dir: Path,
    seed: int,
    device: str,
    timeout: float,
    root: Path | None = None,
    overrides: dict | None = None,
) -> DreamPlaceResult:
    """Place `design` with DREAMPlace, keeping the `fixed` nodes; raises ExternalToolError on any failure."""
    t0 = time.perf_counter()
    found = find_dreamplace(root)
    if found is None:
        where = root or os.environ.get("DREAMPLACE_ROOT") or "third_party/dreamplace/install"
        raise ExternalToolError(f"DREAMPlace not found: {where} holds no dreamplace/Placer.py")
    work_dir = Path(work_dir).resolve()
    fixed = np.asarray(fixed, dtype=bool)
    if fixed.shape != (design.num_nodes,):
        raise FlowError(f"fixed mask has shape {fixed.shape}, expected ({design.num_nodes},)")
    if not (np.isfinite(placement.x[fixed]).all() and np.isfinite(placement.y[fixed]).all()):
        raise FlowError("fixed nodes with NaN/inf positions cannot be handed to DREAMPlace")
    aux = write_input(design, placement, fixed, work_dir / "input")
    result_dir = work_dir / "results"
    params = render_params(
        aux_input=str(aux),
        result_dir=str(result_dir),
        gpu=1 if str(device).startswith("cuda") else 0,
        num_threads=default_threads(),
        seed=seed,
        num_bins=bins_for(design.name, design.num_nodes),
    )
    params = apply_overrides(params, overrides, found)
    params_path = work_dir / "params.json"
    atomic_write_text(params_path, json.dumps(params, indent=2) + "\n")
    out_pl = result_dir / design.name / f"{design.name}.gp.pl"
    if out_pl.exists():
        out_pl.unlink()  # never read a stale result
    log_path = work_dir / "dreamplace.log"
    text = _run(found, params_path, log_path, timeout, params.get("num_threads", 1))
    report = parse_log(text)
    tail = "\n".join(text.splitlines()[-TAIL_LINES:])
    if report.illegal:
        raise ExternalToolError(
            f"DREAMPlace reported an illegal result ({len(report.illegal)} lines; first: {report.illegal[0]})",
            log_path, tail,
        )
    if report.diverged:
        raise ExternalToolError(f"DREAMPlace diverged ({report.diverged[0]})", log_path, tail)
    if not out_pl.is_file():
        raise ExternalToolError(f"DREAMPlace wrote no result {out_pl}", log_path, tail)
    if report.whpwl is None:
        raise ExternalToolError("DREAMPlace's log holds no wHPWL line", log_path, tail)
    placed = _read_back(design, placement, fixed | design.terminal, out_pl, log_path, tail)
    seconds = time.perf_counter() - t0
    log.info("DREAMPlace: wHPWL %.6e in %.1f s (%s)", report.whpwl, seconds, log_path)
    return DreamPlaceResult(placed, float(report.whpwl), log_path, params_path, seconds,
                            dreamplace_version(found), params, report)


def _read_back(design: Design, placement: Placement, fixed: np.ndarray, out_pl: Path, log_path: Path, tail: str):
    """Positions from the `.gp.pl`; fixed nodes exactly as given, every movable node orientation N."""
    try:
        got = read_placement(out_pl, design.with_placement(placement), require_all=False)
    except BookshelfError as exc:
        raise ExternalToolError(f"cannot read DREAMPlace's result: {exc}", log_path, tail) from exc
    if not (np.isfinite(got.x).all() and np.isfinite(got.y).all()):
        raise ExternalToolError(f"DREAMPlace's result {out_pl} holds NaN/inf positions", log_path, tail)
    out = placement.copy()
    mov = ~fixed
    out.x[mov], out.y[mov] = got.x[mov], got.y[mov]
    out.orient[mov] = ORIENT_CODE["N"]
    return out


def _run(root: Path, params_path: Path, log_path: Path, timeout: float, threads: int) -> str:
    """Run Placer.py from the install root; stream its output to `log_path` and the logger."""
    cmd = [_python(), "dreamplace/Placer.py", str(params_path)]
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", str(threads))
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    env["PYTHONUNBUFFERED"] = "1"
    lines: collections.deque[str] = collections.deque()
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log.info("DREAMPlace: %s (cwd %s, timeout %.0f s)", " ".join(cmd), root, timeout)
    with open(log_path, "w", encoding="utf-8") as fh:
        fh.write(f"# cwd: {root}\n# cmd: {' '.join(cmd)}\n")
        fh.flush()
        try:
            proc = subprocess.Popen(
                cmd, cwd=str(root), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True, errors="replace", bufsize=1, start_new_session=True,
            )
        except OSError as exc:
            raise ExternalToolError(f"cannot start DREAMPlace ({' '.join(cmd)}): {exc}", log_path) from exc

        def pump() -> None:
            assert proc.stdout is not None
            for line in proc.stdout:
                fh.write(line)
                fh.flush()
                lines.append(line)
                log.debug("dreamplace| %s", line.rstrip())

        reader = threading.Thread(target=pump, daemon=True)
        reader.start()
        try:
            rc = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill(proc)
            reader.join(5)
            tail = "".join(list(lines)[-TAIL_LINES:])
            raise ExternalToolError(f"DREAMPlace timed out after {timeout:g} s (killed)", log_path, tail) from None
        reader.join(30)
    text = "".join(lines)
    if rc != 0:
        tail = "\n".join(text.splitlines()[-TAIL_LINES:])
        raise ExternalToolError(f"DREAMPlace exited with status {rc}", log_path, tail)
    return text


def _kill(proc: subprocess.Popen) -> None:
    """Terminate the run's whole process group (it was started in its own session)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=5)
            return
        except subprocess.TimeoutExpired:
            continue
