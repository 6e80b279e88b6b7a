"""The prepared device check: on CUDA, the built-in placer side by side with its CPU run on the adaptec1-like
design, and MacroDiff+ sampling (the pipeline, one candidate) on ICCAD04, CPU and CUDA; one JSON.

    python benchmarks/gpu_check.py --out $OUT/gpu_check.json [--benchmarks ../shared/benchmarks] [--quick]

Each case runs in this process, one after the other, each timed by wall and CPU seconds; a case that fails
is recorded with its error and the others go on. Without CUDA it says so and runs the CPU half only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import traceback
from pathlib import Path


def timed(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t, time.process_time() - c


def placer_case(aux: Path, device: str) -> dict:
    from flow.bookshelf import read_design, read_placement
    from flow.placer.api import place

    d = read_design(aux)
    ref = aux.with_name(f"{aux.stem}.ref.pl")
    p = read_placement(ref, d) if ref.is_file() else d.placement
    res, wall, cpu = timed(lambda: place(d, p, seed=0, device=device))
    return {"case": "placer_fixed", "design": aux.stem, "device": device, "hpwl": res.hpwl, "legal": res.legal,
            "wall_s": wall, "cpu_s": cpu, "times": res.times, "iterations": res.iterations}


def sampling_case(design: str, device: str, benchmarks: str | None) -> dict:
    from flow.bookshelf.locate import load_design
    from macrodiff.method import DEFAULT_CKPT
    from macrodiff.sampler import MacroDiffPipeline

    d = load_design(design, benchmarks)
    pipe = MacroDiffPipeline.from_pretrained(DEFAULT_CKPT, device)
    res, wall, cpu = timed(lambda: pipe.sample(d, seed=0, candidates=1, proxy="legal_macro_hpwl",
                                               record_path=False))
    return {"case": "macrodiff_sample", "design": design, "device": device, "wall_s": wall, "cpu_s": cpu,
            "score": res.info["candidates"][0]["score"], "times": res.info["times"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--benchmarks", default=os.environ.get("FLOW_BENCHMARKS", "../shared/benchmarks"))
    ap.add_argument("--work", default="runs/bench", type=Path, help="Cache of the generated adaptec1-like design.")
    ap.add_argument("--quick", action="store_true", help="ibm01 only for sampling.")
    a = ap.parse_args()
    import torch

    from flow.commands.bench import ADAPTEC1, ensure_design

    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    result = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                          "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
                          "torch": torch.__version__}, "cases": []}
    like = Path(a.benchmarks) / "ispd2005-partial" / "adaptec1" / "adaptec1.aux"
    cases = []
    if like.is_file():
        aux, _ = ensure_design(a.work, "adaptec1_like", {"like": like, "seed": 0, **ADAPTEC1})
        cases += [lambda dev=dev: placer_case(aux, dev) for dev in devices]
    designs = ["ibm01"] if a.quick else ["ibm01", "ibm02", "ibm03", "ibm04", "ibm06"]
    cases += [lambda des=des, dev=dev: sampling_case(des, dev, a.benchmarks) for des in designs for dev in devices]
    for case in cases:
        try:
            result["cases"].append(case())
        except Exception as exc:  # one failed case does not stop the others
            result["cases"].append({"error": f"{type(exc).__name__}: {exc}", "trace": traceback.format_exc()[-2000:]})
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(result, indent=2) + "\n")  # after every case: a killed run keeps what it did
        print(json.dumps(result["cases"][-1])[:300], flush=True)


if __name__ == "__main__":
    main()
