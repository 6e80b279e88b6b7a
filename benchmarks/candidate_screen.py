"""How well each cheap score picks MacroDiff+'s best candidate (issue 21: best-of-K within 4x CPU).

For every seed, ``--candidates`` candidates of the ``macrodiff`` pipeline (the last ``--centre`` from the
core centre without the model), each scored by: the legalized macros' HPWL, the macro legalizer's
displacement, the ``place`` proxy (cells placed again from the centre), the ``warm`` proxy (the
candidate's own cells placed on around the legal macros), and, as the truth, the flow's whole cell
placement around its legalized macros (what the place stage does). CPU seconds of each. One JSON line per
candidate, appended (a rerun skips what is done).

    python benchmarks/candidate_screen.py --design ibm06 --seeds 0,1,2,3,4 --out runs/screen/ibm06.jsonl
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", required=True)
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--candidates", type=int, default=4)
    ap.add_argument("--centre", type=int, default=1)
    ap.add_argument("--max-iterations", type=int, default=1000, help="the guidance leg's cap")
    ap.add_argument("--ckpt", default=None)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    torch.set_num_threads(1)
    from flow.bookshelf.locate import load_design
    from flow.placer.api import place
    from macrodiff.method import DEFAULT_CKPT
    from macrodiff.sampler import MacroDiffPipeline, candidate_seed, legalize_candidate, placed_proxy, warm_proxy

    design = load_design(a.design, None)
    pipe = MacroDiffPipeline.from_pretrained(a.ckpt or DEFAULT_CKPT, "cpu")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = {(r["seed"], r["candidate"], r["max_iterations"]) for r in map(json.loads, out.open())} \
        if out.exists() else set()
    for seed in (int(s) for s in a.seeds.split(",")):
        for k in range(a.candidates):
            if (seed, k, a.max_iterations) in done:
                continue
            from_centre = k >= a.candidates - a.centre
            opts = {"max_iterations": a.max_iterations, **({"anchor": 0.0, "start": "centre"} if from_centre else {})}
            sk = candidate_seed(seed, k)
            c0 = time.process_time()
            placed, _, _, guide = pipe.candidate(design, seed=sk, guidance="cells", options=opts,
                                                 use_model=not from_centre, steps=20)
            row = {"design": design.name, "seed": seed, "candidate": k, "model": not from_centre,
                   "max_iterations": a.max_iterations, "iterations": guide.placer.iterations,
                   "overflow": round(guide.placer.overflow, 4), "guide_cpu": time.process_time() - c0}
            c0 = time.process_time()
            legal_p, legal = legalize_candidate(design, placed)
            row.update(macro_hpwl=legal["macro_hpwl"], displacement=legal["displacement_total"],
                       legalize_cpu=time.process_time() - c0)
            c0 = time.process_time()
            row["warm"] = warm_proxy(design, legal_p, guide, sk, None, "cpu")
            row["warm_cpu"] = time.process_time() - c0
            c0 = time.process_time()
            row["place"] = placed_proxy(design, legal_p, sk, None, "cpu")
            row["place_cpu"] = time.process_time() - c0
            c0 = time.process_time()
            row["final"] = place(design, legal_p, seed=seed).hpwl
            row["final_cpu"] = time.process_time() - c0
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}), flush=True)


if __name__ == "__main__":
    main()
