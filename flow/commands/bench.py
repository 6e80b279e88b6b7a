"""`flow bench --suite io`: Bookshelf I/O benchmark on generated ISPD2005-scale designs;
`flow bench --suite placer --mode fixed|mixed --designs ibm01,...`: the built-in placer against
DREAMPlace's reference runs (see flow.placer.bench).

For each design (adaptec1-like from the real adaptec1 nodes/rows/fixed objects; with `--large` a
synthetic bigblue4-scale design of ~2.2M nodes and 8.9M pins), generated once and cached under
`--work`: the time of `flow info` (read_design + summary) against a plain `str.split()` of the
same files (best of N; the first read's time too: numba's import and cache load are in it), the
time of `flow.metrics.hpwl`, and peak memory. Each measurement runs in a fresh
Python process so that its peak RSS is its own.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import click

from flow.commands.common import split_list, threads_option

IO_LIMIT_RATIO = 1.0  # issue 11: `flow info` in at most the time of a bare str.split() of the same files
ADAPTEC1 = {"nets": 221_142, "pins": 944_053}
BIGBLUE4 = {  # ISPD2005 bigblue4: 2,177,353 nodes, 8,170 terminals, 2,229,886 nets, 8,900,078 pins
    "cells": 2_169_183,
    "macros": 500,
    "pads": 7_670,
    "utilization": 0.7,
    "nets": 2_229_886,
    "pins": 8_900_078,
}


def _peak_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _child(code: str, timeout: float) -> dict:
    """Run `code` in a fresh interpreter; it prints one JSON line last."""
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=env, check=False
    )
    if proc.returncode != 0:
        raise click.ClickException(f"benchmark step failed:\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def ensure_design(work: Path, name: str, params: dict, timeout: float = 3600) -> tuple[Path, dict]:
    """The cached generated design `work/name/name.aux` (generated in a child process when missing
    or made with other parameters); returns (aux, ref.json)."""
    out = work / name
    aux, ref = out / f"{name}.aux", out / f"{name}.ref.json"
    want = {k: (str(v) if isinstance(v, Path) else v) for k, v in {**params, "name": name}.items()}
    if aux.exists() and ref.exists():
        info = json.loads(ref.read_text())
        have = {k: v for k, v in info.get("params", {}).items() if k != "generate_seconds"}
        if have == want:
            info["cached"] = True
            return aux, info
    code = (
        "import json, time, resource\n"
        "from flow.generate import generate_to\n"
        f"params = json.loads({json.dumps(json.dumps(want))})\n"
        "t = time.perf_counter()\n"
        f"aux, info = generate_to({str(out)!r}, **params)\n"
        "info['generate_and_write_seconds'] = time.perf_counter() - t\n"
        "info['generate_peak_mb'] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0\n"
        "print(json.dumps(info))\n"
    )
    info = _child(code, timeout)
    # keep the generation figures with the cached design
    from flow.bookshelf.text import atomic_write_text

    atomic_write_text(ref, json.dumps(info, indent=2) + "\n")
    info["cached"] = False
    return aux, info


def measure(aux: Path, repeat: int = 3) -> dict:
    """In this process: split time, read+summary time, HPWL time (best of `repeat`), peak RSS."""
    from flow.bookshelf.reader import read_aux
    from flow.bookshelf.text import read_text

    files = [p for k, p in read_aux(aux).items() if ":" not in k and p is not None]
    size = sum(p.stat().st_size for p in files)
    base_mb = _peak_mb()

    def split_all() -> int:
        return sum(len(read_text(p).split()) for p in files)

    tokens = split_all()  # warms the page cache
    split_peak = _peak_mb()
    from flow.bookshelf import read_design
    from flow.metrics import hpwl
    from flow.metrics.summary import summary

    # split and read alternate, so that both see the same load on a shared machine; best of each
    # (wall, and CPU seconds of this process: the steadier figure where other jobs share the cores)
    split_s = info_s = split_cpu = info_cpu = float("inf")
    design = None
    first = None  # the first read: numba's import and cache load (flow.bookshelf.kernels) in it
    for _ in range(repeat):
        wall, cpu = _timed(split_all)
        split_s, split_cpu = min(split_s, wall), min(split_cpu, cpu)
        design = None
        t, c = time.perf_counter(), time.process_time()
        design = read_design(aux)
        s = summary(design)
        info_s, info_cpu = min(info_s, time.perf_counter() - t), min(info_cpu, time.process_time() - c)
        first = first or (time.perf_counter() - t, time.process_time() - c)
    read_peak = _peak_mb()
    hpwl_s = float("inf")
    value = 0.0
    for _ in range(repeat):
        t = time.perf_counter()
        value = hpwl(design)
        hpwl_s = min(hpwl_s, time.perf_counter() - t)
    return {
        "aux": str(aux),
        "bytes": size,
        "tokens": tokens,
        "nodes": s["nodes"],
        "nets": s["nets"],
        "pins": s["pins"],
        "split_seconds": split_s,
        "info_seconds": info_s,
        "ratio": info_s / split_s if split_s > 0 else float("nan"),
        "split_cpu_seconds": split_cpu,
        "info_cpu_seconds": info_cpu,
        "cpu_ratio": info_cpu / split_cpu if split_cpu > 0 else float("nan"),
        "first_info_seconds": first[0],
        "first_info_cpu_seconds": first[1],
        "kernels": _kernels_used(size),
        "hpwl_seconds": hpwl_s,
        "hpwl": value,
        "baseline_mb": base_mb,
        "split_peak_mb": split_peak,
        "peak_mb": max(read_peak, _peak_mb()),
        "repeat": repeat,
    }


def _kernels_used(nbytes: int) -> bool:
    """Whether a design of `nbytes` is read with the compiled kernels (flow.bookshelf.kernels)."""
    from flow.bookshelf import scan

    with scan.design_bytes(nbytes):
        return scan.kernels_for(0) is not None


def _timed(fn) -> tuple[float, float]:
    """(wall, CPU) seconds of fn()."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def measure_child(aux: Path, repeat: int, timeout: float = 3600) -> dict:
    code = (
        "import json\nfrom pathlib import Path\nfrom flow.commands.bench import measure\n"
        f"print(json.dumps(measure(Path({str(aux)!r}), {int(repeat)})))\n"
    )
    return _child(code, timeout)


def time_cli_info(aux: Path, timeout: float = 3600) -> float:
    """Wall time of the whole `flow info AUX` command in a fresh interpreter (imports included)."""
    t = time.perf_counter()
    cmd = [sys.executable, "-m", "flow.cli", "info", str(aux)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    if proc.returncode != 0:
        raise click.ClickException(f"flow info {aux} failed:\n{proc.stderr[-2000:]}")
    return time.perf_counter() - t


def run_io(work: Path, like: Path | None, large: bool, repeat: int, seed: int) -> dict:
    """The whole I/O suite; returns the JSON-able result."""
    cases = []
    if like is not None:
        cases.append(("adaptec1_like", {"like": like, "seed": seed, **ADAPTEC1}))
    if large:
        cases.append(("bigblue4_scale", {**BIGBLUE4, "seed": seed}))
    if not cases:
        raise click.ClickException("nothing to run: adaptec1 not found (give --like) and --large not set")
    results = []
    for name, params in cases:
        aux, ref = ensure_design(work, name, params)
        click.echo(f"[{name}] {'cached' if ref.get('cached') else 'generated'}: {aux}", err=True)
        m = measure_child(aux, repeat if name != "bigblue4_scale" else max(1, min(repeat, 2)))
        m["cli_info_seconds"] = time_cli_info(aux)
        m["cli_ratio"] = m["cli_info_seconds"] / m["split_seconds"]
        m.update(
            design=name,
            reference_hpwl=ref.get("hpwl"),
            generate_seconds=ref.get("params", {}).get("generate_seconds"),
            generate_and_write_seconds=ref.get("generate_and_write_seconds"),
            generate_peak_mb=ref.get("generate_peak_mb"),
        )
        results.append(m)
    import platform

    return {
        "suite": "io",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "limit_ratio": IO_LIMIT_RATIO,
        "results": results,
    }


def table(result: dict) -> str:
    head = ("design", "nodes", "pins", "MB", "gen s", "split s", "info s", "ratio", "cpu ratio", "1st info s",
            "cli s", "hpwl s", "peak MB", "gen MB")
    lines = ["  ".join(f"{h:>10s}" if i else f"{h:<16s}" for i, h in enumerate(head))]
    for r in result["results"]:

        def f(v, fmt):
            return format(v, fmt) if isinstance(v, int | float) else "-"

        cells = [
            f"{r['design']:<16s}",
            f"{r['nodes']:>10d}",
            f"{r['pins']:>10d}",
            f"{r['bytes'] / 2**20:>10.1f}",
            f"{f(r.get('generate_seconds'), '.2f'):>10s}",
            f"{r['split_seconds']:>10.3f}",
            f"{r['info_seconds']:>10.3f}",
            f"{r['ratio']:>10.2f}",
            f"{f(r.get('cpu_ratio'), '.2f'):>10s}",
            f"{f(r.get('first_info_seconds'), '.3f'):>10s}",
            f"{f(r.get('cli_info_seconds'), '.3f'):>10s}",
            f"{r['hpwl_seconds']:>10.3f}",
            f"{r['peak_mb']:>10.0f}",
            f"{f(r.get('generate_peak_mb'), '.0f'):>10s}",
        ]
        lines.append("  ".join(cells))
    return "\n".join(lines)


def default_like() -> Path | None:
    from flow.bookshelf.locate import benchmarks_dir

    root = benchmarks_dir()
    candidates = [root / "ispd2005-partial" / "adaptec1" / "adaptec1.aux"] if root else []
    candidates.append(Path(__file__).resolve().parents[3] / "shared/benchmarks/ispd2005-partial/adaptec1/adaptec1.aux")
    return next((p for p in candidates if p.exists()), None)


CONGESTION_LIMIT_S = 1.0  # RUDY at ISPD2005 scale (the adaptec1-like design, ~1M pins), one pass


def run_congestion(work: Path, like: Path, repeat: int, seed: int) -> dict:
    """RUDY maps + contest metrics on the adaptec1-like design (its generator's reference placement),
    best of ``repeat`` wall times, in this process after one warm-up."""
    import platform

    from flow.bookshelf import read_design, read_placement
    from flow.metrics.congestion import congestion

    aux, _ = ensure_design(work, "adaptec1_like", {"like": like, "seed": seed, **ADAPTEC1})
    d = read_design(aux)
    ref = aux.with_name(f"{aux.stem}.ref.pl")
    p = read_placement(ref, d) if ref.is_file() else d.placement
    congestion(d, p)  # warm-up (imports, page faults)
    times = [_timed(lambda: congestion(d, p)) for _ in range(repeat)]
    best = min(times)
    m = congestion(d, p)
    return {"suite": "congestion", "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
            "limit_seconds": CONGESTION_LIMIT_S,
            "results": [{"design": "adaptec1_like", "pins": int(d.num_pins), "nets": int(d.num_nets),
                         "seconds": best[0], "cpu_seconds": best[1], **m}]}


def run_placer(designs: list[str], mode: str, work: Path, seed: int, device: str, threads: int = 1) -> dict:
    """The placer suite: `flow.placer.bench.run_placer_bench` (one fresh `flow place` process on `threads`
    threads per design and placer: the built-in one, then DREAMPlace when installed, side by side)."""
    from flow.placer.bench import run_placer_bench

    rows = run_placer_bench(designs, mode, seed=seed, device=device, work=work, threads=threads)
    import platform

    return {
        "suite": "placer",
        "mode": mode,
        "threads": threads,
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        # issue 11's targets: HPWL and CPU time against DREAMPlace's, same input, same run
        "limits": {"hpwl_ratio": 0.99 if mode == "fixed" else 0.98, "cpu_ratio": 1.0 if mode == "fixed" else 1.5},
        "results": rows,
    }


PLACER_COLUMNS = (("design", "design", "s"), ("ref", "reference", "s"), ("HPWL", "hpwl", ".6g"),
                  ("DP HPWL", "dreamplace_hpwl", ".6g"), ("HPWL x", "hpwl_ratio", ".4f"), ("legal", "legal", "s"),
                  ("DP legal", "dreamplace_legal", "s"), ("wall s", "wall_s", ".1f"), ("CPU s", "cpu_s", ".1f"),
                  ("DP wall s", "dreamplace_wall_s", ".1f"), ("DP CPU s", "dreamplace_cpu_s", ".1f"),
                  ("CPU x", "cpu_ratio", ".2f"), ("MB", "peak_mb", ".0f"), ("DP MB", "dreamplace_peak_mb", ".0f"))


def placer_table(result: dict) -> str:
    """One line per design: built-in against DREAMPlace (live: same run; stored: the reference files)."""
    lines = ["  ".join(f"{h:>11s}" for h, _, _ in PLACER_COLUMNS)]
    for r in result["results"]:
        if not r.get("ok"):
            lines.append(f"{r['design']:>9s}  FAILED after {r['wall_s']:.1f} s: {r.get('error', '')}")
            continue
        cells = []
        for _, key, fmt in PLACER_COLUMNS:
            v = r.get(key)
            cells.append(format(v, fmt) if isinstance(v, int | float) and not isinstance(v, bool) else str(v or "-"))
        lines.append("  ".join(f"{c:>11s}" for c in cells))
        if r.get("dreamplace_error"):
            lines.append(f"{'':>9s}  DREAMPlace failed: {r['dreamplace_error']}")
    return "\n".join(lines)


@click.command()
@click.option("--suite", type=click.Choice(["io", "placer", "congestion"]), default="io", show_default=True,
              help="Which benchmark.")
@click.option("--large", is_flag=True, help="Also the bigblue4-scale design (~2.2M nodes, 8.9M pins; minutes, GBs).")
@click.option("--no-adaptec1", is_flag=True, help="Skip the adaptec1-like design.")
@click.option("--like", type=click.Path(dir_okay=False, exists=True), default=None,
              help="adaptec1 .aux (default: found under $FLOW_BENCHMARKS).")
@click.option("--work", type=click.Path(file_okay=False), default="runs/bench", show_default=True,
              help="Cache folder for the generated designs (placer suite: its placements and logs).")
@click.option("--repeat", default=3, show_default=True, type=click.IntRange(min=1), help="Best of N timings.")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--mode", type=click.Choice(["fixed", "mixed"]), default="fixed", show_default=True,
              help="Placer suite: cells around DREAMPlace's macros (fixed) or mixed-size placement.")
@click.option("--designs", default="ibm01,ibm02,ibm03,ibm04,ibm06", show_default=True,
              help="Placer suite: comma-separated designs.")
@click.option("--device", default="cpu", show_default=True, help="Placer suite: torch device.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Where to write the JSON result (default: WORK/bench_io.json or WORK/bench_placer_MODE.json).")
@threads_option
def bench(suite, large, no_adaptec1, like, work, repeat, seed, mode, designs, device, json_path, threads) -> None:
    """I/O suite: time `flow info` (read + summary) against str.split() of the same files, HPWL, peak
    memory. Placer suite: the built-in placer and DREAMPlace side by side on the same input, one after the
    other (HPWL, legality, wall and CPU seconds and peak memory of a fresh `flow place` process each, on
    --threads threads both, ratios); without a DREAMPlace install, against its stored reference runs."""
    from flow.bookshelf.text import atomic_write_text
    from flow.placer.threads import resolve_threads

    work_dir = Path(work)
    if suite == "congestion":
        like_path = Path(like) if like else default_like()
        if like_path is None:
            raise click.ClickException("the congestion suite needs adaptec1 (give --like)")
        result = run_congestion(work_dir, like_path, repeat, seed)
        out = Path(json_path) if json_path else work_dir / "bench_congestion.json"
        atomic_write_text(out, json.dumps(result, indent=2) + "\n")
        r = result["results"][0]
        click.echo(f"{r['design']}: {r['pins']:,} pins, {r['nets']:,} nets, {r['gcells']}x{r['gcells']} g-cells: "
                   f"RUDY + metrics {r['seconds']:.3f} s wall (best of {repeat}), {r['cpu_seconds']:.3f} s CPU; "
                   f"ACE(10%) {r['ace_10']:.4f}, peak {r['peak']:.4f}  (limit {CONGESTION_LIMIT_S:g} s)")
        click.echo(f"json: {out}")
        return
    if suite == "placer":
        names = split_list(designs)
        result = run_placer(names, mode, work_dir / "placer", seed, device, resolve_threads(threads))
        out = Path(json_path) if json_path else work_dir / f"bench_placer_{mode}.json"
        atomic_write_text(out, json.dumps(result, indent=2) + "\n")
        click.echo(placer_table(result))
        click.echo(f"json: {out}")
        lim = result["limits"]
        bad = [r["design"] for r in result["results"]
               if not r.get("ok") or not r.get("legal") or r.get("hpwl_ratio", 9) > lim["hpwl_ratio"]
               or r.get("cpu_ratio", 9) > lim["cpu_ratio"]]
        if bad:
            click.echo(f"outside the targets (HPWL x{lim['hpwl_ratio']:g}, CPU x{lim['cpu_ratio']:g}, legal): "
                       f"{', '.join(bad)}")
        return
    like_path = None if no_adaptec1 else (Path(like) if like else default_like())
    result = run_io(work_dir, like_path, large, repeat, seed)
    out = Path(json_path) if json_path else work_dir / "bench_io.json"
    atomic_write_text(out, json.dumps(result, indent=2) + "\n")
    click.echo(table(result))
    bad = [r["design"] for r in result["results"] if r["ratio"] > result["limit_ratio"]]
    click.echo(f"json: {out}")
    if bad:
        click.echo(f"ratio above {result['limit_ratio']:g} on: {', '.join(bad)}")
