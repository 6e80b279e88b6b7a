"""`run_dreamplace`: one DREAMPlace run in a subprocess, fenced by checks.

work_dir/
  input/<design>.{aux,nodes,nets,wts,pl,scl}   normalized Bookshelf (fixed objects /FIXED as oriented, movable N)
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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from flow.bookshelf import write_design
from flow.bookshelf.reader import read_pl
from flow.bookshelf.text import atomic_write_text
from flow.design import ORIENT_CODE, Design, Placement
from flow.dreamplace.locate import dreamplace_version, find_dreamplace
from flow.dreamplace.log import LogReport, parse_log
from flow.dreamplace.params import apply_overrides, bins_for, default_threads, render_params, result_path
from flow.errors import BookshelfError, ExternalToolError, FlowError

log = logging.getLogger(__name__)
TAIL_LINES = 40


@dataclass
class DreamPlaceResult:
    """A finished run: the placement read back (fixed nodes exactly as given, movable ones N).
    `illegal` holds DREAMPlace's own illegal-result verdict (one line: kinds, the first log lines), empty for
    a legal run; it is non-empty only when the caller passed `accept_illegal=True`."""

    placement: Placement
    whpwl: float
    log_path: Path
    params_path: Path
    seconds: float
    version: str
    params: dict = field(default_factory=dict)
    report: LogReport | None = None
    illegal: list[str] = field(default_factory=list)


def _python() -> str:
    return os.environ.get("DREAMPLACE_PYTHON") or sys.executable


# Limbo's Bookshelf scanner (the parser DREAMPlace links): a name is a STRING token, a letter then letters,
# digits or `_,.$-[]/`; a bare keyword (case-insensitive) is read as that keyword instead
_NAME_TOKEN = r"[A-Za-z][A-Za-z0-9_,.$\-\[\]/]*"
_KEYWORDS = frozenset(k.upper() for k in """
    NumNets NumPins NumNodes NumTerminals NumNonRectangularNodes NumRows CoreRow Horizontal Vertical Coordinate
    Height Sitewidth Sitespacing Siteorient Sitesymmetry SubrowOrigin NumSites End terminal_NI terminal UCLA
    NetDegree scl nodes nets pl wts shapes route aux FIXED /FIXED FIXED_NI /FIXED_NI PLACED /PLACED UNPLACED
    /UNPLACED O I B N S W E FN FS FW FE Grid VerticalCapacity HorizontalCapacity MinWireWidth MinWireSpacing
    ViaSpacing GridOrigin TileSize BlockagePorosity NumNiTerminals NumBlockageNodes""".split())


def check_names(design: Design) -> None:
    """Fail early, with the name, where DREAMPlace's Bookshelf scanner would not read a node or net name."""
    for what, names in (("node", design.node_names), ("net", design.net_names)):
        s = pd.Series(np.asarray(names, dtype=object), dtype=object).astype(str)
        bad = ~s.str.fullmatch(_NAME_TOKEN) | s.str.upper().isin(_KEYWORDS)
        if bad.any():
            first = s[bad].iloc[0]
            raise FlowError(f"{int(bad.sum())} {what} name(s) DREAMPlace's Bookshelf parser cannot read, e.g. "
                            f"{first!r} (a name must start with a letter, hold only letters, digits and _,.$-[]/, "
                            f"and not be a keyword)")


def write_input(design: Design, placement: Placement, fixed: np.ndarray, out_dir: Path) -> Path:
    """The normalized Bookshelf copy DREAMPlace reads: every node in `fixed` (and every terminal)
    written /FIXED in its own orientation, every movable node in orientation N. DREAMPlace 4.x turns a fixed
    node to N itself (PyPlaceDB::convertOrient: footprint and pin offsets rotated and flipped exactly as
    `flow.metrics.hpwl.oriented_offsets` does, for all eight orientations), so it sees the geometry the
    flow evaluates, and the same input, to the unit, as DREAMPlace run by hand on the design's own files
    (its pins snap to integer offsets before the turn, so a copy turned by the flow would not be)."""
    fixed = np.asarray(fixed, dtype=bool) | design.terminal
    p = placement.copy()
    p.orient[~fixed] = ORIENT_CODE["N"]
    p.fixed_flag = fixed.copy()
    lost = ~fixed & ~(np.isfinite(p.x) & np.isfinite(p.y))
    if lost.any():  # movable nodes without a position start at the core centre (DREAMPlace re-inits them)
        xl, yl, xh, yh = design.core
        p.x[lost], p.y[lost] = (xl + xh) / 2, (yl + yh) / 2
    out_dir.mkdir(parents=True, exist_ok=True)
    return write_design(design.with_placement(p), out_dir, name=design.name, placement=p, fixed=fixed)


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
    accept_illegal: bool = False,
) -> DreamPlaceResult:
    """Place `design` with DREAMPlace, keeping the `fixed` nodes; raises ExternalToolError on any failure.
    With `accept_illegal`, a run that finished but whose log declares its result illegal (a legal flag 0,
    a failed greedy legalization, a macro overlap) is returned with those lines in `illegal`, for the
    caller to check and repair; a crash, divergence, missing or unreadable result still raises."""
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
    check_names(design)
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
    _warn_off_grid(design, placement, fixed | design.terminal)
    params_path = work_dir / "params.json"
    atomic_write_text(params_path, json.dumps(params, indent=2) + "\n")
    out_pl = result_path(result_dir, aux)
    if out_pl.exists():
        out_pl.unlink()  # never read a stale result
    # Placer.py creates <result_dir>/<design> with an unquoted `os.system("mkdir -p ...")` only when it is
    # missing: create it here so a path with spaces or shell characters cannot go astray
    out_pl.parent.mkdir(parents=True, exist_ok=True)
    log_path = work_dir / "dreamplace.log"
    rc, text = _run(found, params_path, log_path, timeout, params.get("num_threads", 1), device)
    report = parse_log(text)
    tail = "\n".join(text.splitlines()[-TAIL_LINES:])
    if rc != 0:
        why = f"exited with status {rc}" if rc > 0 else f"was killed by {_signal_name(-rc)}"
        raise ExternalToolError(f"DREAMPlace {why}{_fatal_hint(report)}", log_path, tail)
    if report.illegal and not accept_illegal:
        raise ExternalToolError(f"DREAMPlace reported an illegal result ({illegal_summary(report)})", log_path, tail)
    if report.diverged:
        raise ExternalToolError(f"DREAMPlace diverged ({report.diverged[0]})", log_path, tail)
    if not out_pl.is_file():
        raise ExternalToolError(f"DREAMPlace wrote no result {out_pl}{_fatal_hint(report)}", log_path, tail)
    if params.get("legalize_flag") and not report.legalized:
        raise ExternalToolError("DREAMPlace's log shows no legalization step (`Start legalization` / "
                                "`legalization takes`), so the result's legality is unknown", log_path, tail)
    if report.whpwl is None:
        raise ExternalToolError("DREAMPlace's log holds no wHPWL line", log_path, tail)
    for note in report.notes[:3]:
        log.info("DREAMPlace (not a failure): %s", note)
    if report.rolled_back:
        log.warning("DREAMPlace stopped its global placement early: its divergence check fired and it rolled "
                    "back to its best iterate, then legalized and detail-placed that as usual (%s)", log_path)
    placed = _read_back(design, placement, fixed | design.terminal, out_pl, log_path, tail)
    seconds = time.perf_counter() - t0
    log.info("DREAMPlace: wHPWL %.6e in %.1f s (%s)", report.whpwl, seconds, log_path)
    illegal = [illegal_summary(report)] if report.illegal else []
    if illegal:
        log.info("DREAMPlace reported an illegal result, returned for repair: %s", illegal[0])
    return DreamPlaceResult(placed, float(report.whpwl), log_path, params_path, seconds,
                            dreamplace_version(found), params, report, illegal)


def illegal_summary(report: LogReport) -> str:
    """DREAMPlace's illegal-result verdict in one line: kinds, count, first verdict line, first check line."""
    evidence = f"; legality check: {report.check_errors[0]}" if report.check_errors else ""
    return (f"{', '.join(report.illegal_kinds)}; {len(report.illegal)} lines; first: "
            f"{report.illegal[0].split(': ', 1)[1]}{evidence}")


def _signal_name(sig: int) -> str:
    try:
        return signal.Signals(sig).name
    except ValueError:
        return f"signal {sig}"


def _fatal_hint(report: LogReport) -> str:
    """The log line that explains a crash or a missing result, if there is one."""
    if not report.fatal:
        return ""
    line = report.fatal[0]
    if "CANNOT enable GPU without CUDA compiled" in line:
        return " (this DREAMPlace build has no CUDA: run with --device cpu)"
    return f" ({line})"


def _warn_off_grid(design: Design, placement: Placement, fixed: np.ndarray) -> None:
    """DREAMPlace's database holds integer coordinates (place_io Object::coordinate_type is int): a fixed
    node at a fractional position or with a fractional size is rounded there, which can shift it against
    the geometry the flow evaluates."""
    vals = np.concatenate([placement.x[fixed], placement.y[fixed], design.width[fixed], design.height[fixed]])
    vals = vals[np.isfinite(vals)]
    off = np.abs(vals - np.round(vals)) > 1e-6
    if off.any():
        log.warning("DREAMPlace: %d fixed-node coordinates/sizes are not integers; DREAMPlace rounds them",
                    int(off.sum()))


def _read_back(design: Design, placement: Placement, fixed: np.ndarray, out_pl: Path, log_path: Path, tail: str):
    """Positions from the `.gp.pl`; fixed nodes exactly as given, every movable node orientation N.
    DREAMPlace's writer lists every node with integer coordinates, so a movable node missing from the file
    or placed outside the row area (a NaN cast to int reads as -2147483648) is a broken result."""
    try:
        names, x, y = read_pl(out_pl)[:3]
    except BookshelfError as exc:
        raise ExternalToolError(f"cannot read DREAMPlace's result: {exc}", log_path, tail) from exc
    idx = design.node_index(names)
    if (idx < 0).any():
        raise ExternalToolError(f"DREAMPlace's result {out_pl} names an unknown node {names[idx < 0][0]!r}",
                                log_path, tail)
    got = placement.copy()
    got.x[idx], got.y[idx] = x, y
    mov = ~fixed
    listed = np.zeros(design.num_nodes, dtype=bool)
    listed[idx] = True
    if (mov & ~listed).any():
        first = design.node_names[np.flatnonzero(mov & ~listed)[0]]
        raise ExternalToolError(f"DREAMPlace's result {out_pl} lacks {int((mov & ~listed).sum())} movable "
                                f"node(s), e.g. {first!r}", log_path, tail)
    if not (np.isfinite(got.x).all() and np.isfinite(got.y).all()):
        raise ExternalToolError(f"DREAMPlace's result {out_pl} holds NaN/inf positions", log_path, tail)
    xl, yl, xh, yh = design.core
    tol = 1.0  # DREAMPlace rounds to integers
    out_of_core = mov & ((got.x < xl - tol) | (got.y < yl - tol) | (got.x + design.width > xh + tol)
                         | (got.y + design.height > yh + tol))
    if out_of_core.any():
        i = int(np.flatnonzero(out_of_core)[0])
        raise ExternalToolError(
            f"DREAMPlace's result puts {int(out_of_core.sum())} movable node(s) outside the rows, e.g. "
            f"{design.node_names[i]!r} at ({got.x[i]:.10g}, {got.y[i]:.10g})", log_path, tail)
    out = placement.copy()
    out.x[mov], out.y[mov] = got.x[mov], got.y[mov]
    out.orient[mov] = ORIENT_CODE["N"]
    return out


def _run(root: Path, params_path: Path, log_path: Path, timeout: float, threads: int,
         device: str = "cpu") -> tuple[int, str]:
    """Run Placer.py from the install root; stream its output to `log_path` and the logger; (status, text)."""
    cmd = [_python(), "dreamplace/Placer.py", str(params_path)]
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", str(threads))
    # DREAMPlace takes `gpu` as a flag and uses torch's default CUDA device: `cuda:N` picks device N through
    # CUDA_VISIBLE_DEVICES (unless the caller already set it)
    dev = str(device)
    if dev.startswith("cuda:") and dev[5:].isdigit() and "CUDA_VISIBLE_DEVICES" not in env:
        env["CUDA_VISIBLE_DEVICES"] = dev[5:]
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
    return rc, "".join(lines)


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
