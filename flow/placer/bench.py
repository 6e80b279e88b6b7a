"""Placer benchmark: the built-in placer and DREAMPlace side by side on the same input.

Each design is placed by a fresh `flow place` process (1 thread), the built-in placer then, when it is
installed, DREAMPlace (`flow place --placer dreamplace`, the flow's adapter), one after the other in the
same run: wall and CPU seconds and peak memory of each process tree, HPWL, legality and macro positions
checked here on the written .pl, and the ratios built-in / DREAMPlace. Without an install the ratios are
taken against the stored reference runs (../shared/reference/dreamplace-iccad04, another machine's
figures), and the rows say so.
"""

from __future__ import annotations

import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flow.errors import FlowError

DESIGNS = ("ibm01", "ibm02", "ibm03", "ibm04", "ibm06")


def reference_dir(benchmarks: Path | None = None) -> Path:
    from flow.bookshelf.locate import benchmarks_dir

    b = benchmarks_dir(benchmarks)
    if b is None:
        raise FlowError("FLOW_BENCHMARKS / --benchmarks is not set")
    return Path(b).resolve().parent / "reference" / "dreamplace-iccad04"


def read_reference(ref_dir: Path) -> dict[tuple[str, str], dict]:
    with open(ref_dir / "reference.csv", newline="") as f:
        return {(r["design"], r["run"]): r for r in csv.DictReader(f)}


DREAMPLACE_TIMEOUT = 6 * 3600.0


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


# runs a command and reports the peak resident memory of its process tree (the largest process)
_LAUNCHER = ("import resource, subprocess, sys; p = subprocess.run(sys.argv[1:]); "
             "print('PEAK_RSS_KB', resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); "
             "sys.exit(p.returncode)")


def _peak_mb(stderr: str) -> float | None:
    for line in reversed(stderr.splitlines()):
        if line.startswith("PEAK_RSS_KB "):
            return round(int(line.split()[1]) / 1024, 1)
    return None


def generated_reference(design: str) -> Path | None:
    """A `flow generate` design's hidden legal placement (`<name>.ref.pl` beside its `.aux`), whose macros
    the fixed mode keeps; None otherwise (the design's own macros are kept)."""
    p = Path(design)
    ref = p.with_name(f"{p.stem}.ref.pl")
    return ref if p.suffix == ".aux" and ref.is_file() else None


def run_one(design: str, mode: str, *, benchmarks: Path | None = None, seed: int = 0, device: str = "cpu",
            work: Path | None = None, extra: list[str] | None = None, placer: str = "builtin",
            refs: dict | None = None, threads: int = 1) -> dict:
    """Place one design in `mode` ('fixed' or 'mixed') with `placer` in a child process and measure it
    (wall, CPU, peak memory, HPWL, legality, macros kept). Fixed mode keeps DREAMPlace's stored macros
    of an ICCAD04 design (`refs`: :func:`read_reference`), else a generated design's reference macros,
    else the design's own."""
    from flow.bookshelf import read_placement
    from flow.bookshelf.locate import load_design
    from flow.metrics import hpwl
    from flow.metrics.legality import check_legality

    if mode not in ("fixed", "mixed"):
        raise FlowError(f"unknown bench mode {mode!r}")
    refs = read_reference(reference_dir(benchmarks)) if refs is None else refs  # the stored runs need the folder
    d = load_design(design, benchmarks)
    name = d.name
    work = Path(work or tempfile.mkdtemp(prefix=f"bench_{name}_"))
    work.mkdir(parents=True, exist_ok=True)
    out = work / f"{name}.{mode}.{placer}.pl"
    cmd = [sys.executable, "-c", _LAUNCHER, sys.executable, "-c", "from flow.cli import main; main()", "place",
           design, "--seed", str(seed), "--out", str(out), "--device", device, "--placer", placer, "--quiet",
           "--threads", str(threads)]
    if placer == "builtin":
        cmd += ["--log", str(work / f"{name}.{mode}.log")]
    else:  # a bigblue4-scale design on one thread takes DREAMPlace longer than flow place's default hour
        cmd += ["--timeout", str(DREAMPLACE_TIMEOUT)]
    stored = (name, "fixed_macros") in refs  # ICCAD04: DREAMPlace's macros and runs are stored
    macros_pl = reference_dir(benchmarks) / f"{name}.macros.pl" if stored else generated_reference(design)
    if mode == "mixed":
        cmd += ["--mixed"]
    elif macros_pl is not None:
        cmd += ["--fixed-macros", str(macros_pl)]
    if benchmarks:
        cmd += ["--benchmarks", str(benchmarks)]
    cmd += list(extra or [])
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    cpu0 = _child_cpu()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    cpu = _child_cpu() - cpu0
    row: dict = {"design": name, "mode": mode, "placer": placer, "threads": threads, "wall_s": round(wall, 2),
                 "cpu_s": round(cpu, 2),
                 "peak_mb": _peak_mb(proc.stderr), "cells": int(d.cell_mask.sum()), "macros": int(d.macro_mask.sum()),
                 "pins": int(d.num_pins), "nets": int(d.num_nets)}
    if proc.returncode != 0:
        text = "\n".join(ln for ln in (proc.stderr or proc.stdout).splitlines() if not ln.startswith("PEAK_RSS_KB"))
        row.update(ok=False, error=text.strip()[-400:])
        return row
    placed = read_placement(out, d)
    row.update(ok=True, hpwl=hpwl(d, placed), legal=bool(check_legality(d, placed).legal))
    if mode == "fixed":
        mac = read_placement(macros_pl, d, require_all=False) if macros_pl is not None else d.placement
        m = d.macro_mask
        row["macros_untouched"] = bool(np.array_equal(placed.x[m], mac.x[m]) and np.array_equal(placed.y[m], mac.y[m]))
    return row


def against_stored(row: dict, refs: dict) -> dict:
    """The row with its ratios to DREAMPlace's stored reference run (``reference`` none without one)."""
    name, mode = row["design"], row["mode"]
    if not row.get("ok") or (name, "fixed_macros") not in refs:
        return {**row, "reference": "none"} if row.get("ok") else row
    if mode == "fixed":
        ref = refs[(name, "fixed_macros")]
        dp_h, dp_t = float(ref["hpwl_exact"]), float(ref["wall_s"])
    else:
        a, b = refs[(name, "mixed_size")], refs[(name, "mixed_size_1thread")]
        dp_h = min(float(a["hpwl_exact"]), float(b["hpwl_exact"]))
        dp_t = float(b["wall_s"])
    return {**row, "reference": "stored", "dreamplace_hpwl": dp_h, "hpwl_ratio": round(row["hpwl"] / dp_h, 4),
            "dreamplace_wall_s": dp_t, "wall_ratio": round(row["wall_s"] / dp_t, 2),
            "cpu_ratio": round(row["cpu_s"] / dp_t, 2)}


def against_live(builtin: dict, dp: dict) -> dict:
    """The built-in row with its ratios to the DREAMPlace row of the same run."""
    row = {**builtin, "reference": "live", "dreamplace_ok": bool(dp.get("ok")), "dreamplace_legal": dp.get("legal"),
           "dreamplace_hpwl": dp.get("hpwl"), "dreamplace_wall_s": dp.get("wall_s"),
           "dreamplace_cpu_s": dp.get("cpu_s"), "dreamplace_peak_mb": dp.get("peak_mb"),
           "dreamplace_error": dp.get("error")}
    if builtin.get("ok") and dp.get("ok"):
        row.update(hpwl_ratio=round(builtin["hpwl"] / dp["hpwl"], 4),
                   wall_ratio=round(builtin["wall_s"] / dp["wall_s"], 2),
                   cpu_ratio=round(builtin["cpu_s"] / max(dp["cpu_s"], 1e-9), 2))
        if builtin.get("peak_mb") and dp.get("peak_mb"):
            row["memory_ratio"] = round(builtin["peak_mb"] / dp["peak_mb"], 2)
    return row


def run_placer_bench(designs=DESIGNS, mode: str = "fixed", *, benchmarks: Path | None = None, seed: int = 0,
                     device: str = "cpu", work: Path | None = None, live: bool | None = None,
                     threads: int = 1) -> list[dict]:
    """One row per design (see :func:`run_one`): the built-in placer, then (``live``; default: when
    DREAMPlace is installed) DREAMPlace on the same input, compared in the row; else compared with the
    stored reference run."""
    if live is None:
        from flow.stages.placers import dreamplace_root

        live = dreamplace_root() is not None
    refs = read_reference(reference_dir(benchmarks))
    rows = []
    for d in designs:
        sub = Path(d).stem if d.endswith(".aux") else d  # a design given as a path: its name
        kw = dict(benchmarks=benchmarks, seed=seed, device=device, refs=refs, threads=threads,
                  work=None if work is None else Path(work) / sub)
        row = run_one(d, mode, **kw)
        rows.append(against_live(row, run_one(d, mode, placer="dreamplace", **kw)) if live
                    else against_stored(row, refs))
    return rows


def run_generated_check(cells: int = 2000, macros: int = 10, pads: int = 40, seed: int = 0, nets: int | None = None,
                        pins: int | None = None, device: str = "cpu", like: Path | None = None,
                        log_path: Path | None = None) -> dict:
    """Place a generated design (flow.generate) in-process, macros fixed at the reference positions;
    HPWL ratio to its hidden reference."""
    import torch

    from flow.generate import generate_design
    from flow.metrics import hpwl
    from flow.placer import place

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    d, ref = generate_design(cells=cells, macros=macros, pads=pads, seed=seed, nets=nets, pins=pins, like=like)
    t_gen = time.perf_counter() - t0
    p = d.placement.copy()
    p.fixed_flag[d.macro_mask] = True
    p.x[d.macro_mask], p.y[d.macro_mask] = ref.x[d.macro_mask], ref.y[d.macro_mask]
    t0 = time.perf_counter()
    res = place(d, p, seed=seed, device=device, log_path=log_path, progress=False)
    t = time.perf_counter() - t0
    h_ref = hpwl(d, ref)
    return {"design": d.name, "cells": int(d.cell_mask.sum()), "pins": int(d.num_pins), "hpwl": res.hpwl,
            "reference_hpwl": h_ref, "ratio": round(res.hpwl / h_ref, 4), "legal": res.legal,
            "place_s": round(t, 2), "generate_s": round(t_gen, 2),
            "times": {k: round(v, 2) for k, v in res.times.items()}}
