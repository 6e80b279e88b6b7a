"""The ceiling of the model's share (issue 21): MacroDiff+'s pipeline from an oracle's macros.

The ``macrodiff`` candidate's placement (the flat cell guidance from the "model's" macros, started as
``--guide-options`` say, then the macro legalizer and the flow's warm cells placement with detailed placement)
is run with the model's x0 replaced by the macros of a given placement (``--oracle``, a ``.pl``: the best placement any
method found, a generated design's hidden reference). What it ends at, against ``guidance-only``'s mean, is the
most a model that predicted those macros exactly could give through this pipeline. One JSON line per run,
appended (a rerun skips what is done; rows of options ``{}`` in the committed
``benchmarks/results/start_screen/oracle.jsonl`` ran before 21a4fce, so with the former pinned start).

    python benchmarks/oracle_start.py --design ibm06 --oracle runs/bench36/ibm06/guidance-only/seed3/04-final.pl \
        --tag best --seeds 0,1,2 --out runs/s37/oracle.jsonl
    python benchmarks/oracle_start.py --design ibm06 --oracle ... --guide-options '{"start_scale": 1, "anchor": 1}'
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch


def run_one(design, oracle_pl: str, seed: int, guide_options: dict) -> dict:
    """One candidate from the oracle's macros: the oracle's and the legalized macros' HPWL, the legalizer's
    displacement and the final HPWL (the flow's place stage from the candidate's cells)."""
    from flow.bookshelf.reader import read_placement
    from flow.metrics import macro_hpwl
    from flow.placer.api import place
    from macrodiff.cellguide import CellGuidance, CellGuidanceConfig
    from macrodiff.graph import build_graph, placement_from_positions
    from macrodiff.sampler import candidate_seed, legalize_candidate

    oracle = read_placement(Path(oracle_pl), design, require_all=False)
    graph = build_graph(design)
    x0 = build_graph(design, oracle)["cell"].pos[graph["cell"].movable].float()
    sk = candidate_seed(seed, 0)
    torch.manual_seed(sk)
    c0 = time.process_time()
    guide = CellGuidance(design, graph, config=CellGuidanceConfig(**guide_options), seed=sk)
    x, _ = guide(graph, x0, step=0, num_steps=1)
    placed = placement_from_positions(design, graph, x, orient_n=True)
    legal_p, legal = legalize_candidate(design, placed)
    guide_cpu = time.process_time() - c0
    c0 = time.process_time()
    cells, weight = guide.warm_cells(legal_p)
    final = place(design, cells, seed=seed, warm_weight=weight).hpwl
    return {"oracle_macro_hpwl": macro_hpwl(design, oracle), "macro_hpwl": legal["macro_hpwl"],
            "displacement": legal["displacement_total"], "iterations": guide.placer.iterations,
            "guide_cpu": guide_cpu, "final_warm": final, "final_cpu": time.process_time() - c0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", required=True)
    ap.add_argument("--oracle", required=True, help="a .pl of the design whose macros replace the model's x0")
    ap.add_argument("--tag", default="oracle")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--guide-options", default="{}", help="cell guidance keys (JSON)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    torch.set_num_threads(1)
    from flow.bookshelf.locate import load_design

    design = load_design(a.design, None)
    opts = json.loads(a.guide_options)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = {(r["design"], r["tag"], r["seed"], json.dumps(r["options"], sort_keys=True))
            for r in map(json.loads, out.open())} if out.exists() else set()
    for seed in (int(s) for s in a.seeds.split(",")):
        key = (design.name, a.tag, seed, json.dumps(opts, sort_keys=True))
        if key in done:
            continue
        row = {"design": design.name, "tag": a.tag, "oracle": a.oracle, "seed": seed, "options": opts,
               **run_one(design, a.oracle, seed, opts)}
        with out.open("a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
