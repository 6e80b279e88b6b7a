"""Placer benchmark against DREAMPlace's reference runs (../shared/reference/dreamplace-iccad04).

Each design is placed by a fresh `flow place` process (1 thread, like the reference), so the wall
time is the whole process as in `reference.csv`; CPU seconds of the child are reported too (the
machine may be shared). HPWL, legality and macro positions are checked here on the written .pl.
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


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_one(design: str, mode: str, *, benchmarks: Path | None = None, seed: int = 0, device: str = "cpu",
            work: Path | None = None, extra: list[str] | None = None) -> dict:
    """Place one design in `mode` ('fixed' or 'mixed') in a child process and evaluate it."""
    from flow.bookshelf import read_placement
    from flow.bookshelf.locate import load_design
    from flow.metrics import hpwl
    from flow.metrics.legality import check_legality

    ref_dir = reference_dir(benchmarks)
    refs = read_reference(ref_dir)
    d = load_design(design, benchmarks)
    work = Path(work or tempfile.mkdtemp(prefix=f"bench_{design}_"))
    work.mkdir(parents=True, exist_ok=True)
    out = work / f"{design}.{mode}.pl"
    cmd = [sys.executable, "-c", "from flow.cli import main; main()", "place", design, "--seed", str(seed),
           "--out", str(out), "--device", device, "--log", str(work / f"{design}.{mode}.log"), "--quiet"]
    macros_pl = ref_dir / f"{design}.macros.pl"
    if mode == "fixed":
        cmd += ["--fixed-macros", str(macros_pl)]
    elif mode == "mixed":
        cmd += ["--mixed"]
    else:
        raise FlowError(f"unknown bench mode {mode!r}")
    if benchmarks:
        cmd += ["--benchmarks", str(benchmarks)]
    cmd += list(extra or [])
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cpu0 = _child_cpu()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    cpu = _child_cpu() - cpu0
    row: dict = {"design": design, "mode": mode, "wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}
    if proc.returncode != 0:
        row.update(ok=False, error=(proc.stderr or proc.stdout).strip()[-400:])
        return row
    placed = read_placement(out, d)
    rep = check_legality(d, placed)
    h = hpwl(d, placed)
    row.update(ok=True, hpwl=h, legal=bool(rep.legal))
    if mode == "fixed":
        ref = refs[(design, "fixed_macros")]
        mac = read_placement(macros_pl, d, require_all=False)
        m = d.macro_mask
        row["macros_untouched"] = bool(np.array_equal(placed.x[m], mac.x[m]) and np.array_equal(placed.y[m], mac.y[m]))
        dp_h, dp_t = float(ref["hpwl_exact"]), float(ref["wall_s"])
    else:
        a, b = refs[(design, "mixed_size")], refs[(design, "mixed_size_1thread")]
        dp_h = min(float(a["hpwl_exact"]), float(b["hpwl_exact"]))
        dp_t = float(b["wall_s"])
    row.update(dreamplace_hpwl=dp_h, hpwl_ratio=round(h / dp_h, 4), dreamplace_wall_s=dp_t,
               wall_ratio=round(wall / dp_t, 2), cpu_ratio=round(cpu / dp_t, 2))
    return row


def run_placer_bench(designs=DESIGNS, mode: str = "fixed", *, benchmarks: Path | None = None, seed: int = 0,
                     device: str = "cpu", work: Path | None = None) -> list[dict]:
    """One row per design (see :func:`run_one`)."""
    return [run_one(d, mode, benchmarks=benchmarks, seed=seed, device=device,
                    work=None if work is None else Path(work) / d) for d in designs]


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
