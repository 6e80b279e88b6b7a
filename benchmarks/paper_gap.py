"""Why the paper-faithful MacroDiff+ is far from mixed-size placement on ICCAD04 (issue 21): its guidance
started at the answer.

Per design: the flow's mixed-size placement (the kind of reference the paper-faithful checkpoint learns
from) gives the macros; then the paper's guidance (``full``: Adam on WA-HPWL of the macro nets + overlap,
Appendix C) runs once, as at the last DDIM step, from exactly those macros. Both are legalized and the
std cells placed around them by the built-in placer (the flow's place stage, exact HPWL). If the guidance's
own loss goes down while the final HPWL goes up, the paper's objective, not the model, sets the gap: a
perfect model, sampled with that guidance, would end there. One JSON line per design and setting.

    python benchmarks/paper_gap.py --designs ibm01,ibm02,ibm03,ibm04 --out runs/paper/gap.jsonl
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

SETTINGS = ((100, 0.01), (300, 0.05))  # (K, eta): the flow's ICCAD04 default, the paper's smallest row


def guided_from(design, reference, steps: int, lr: float) -> tuple:
    """The paper's guidance run once from the reference's macros; returns (placement, loss info)."""
    from macrodiff.graph import build_graph, placement_from_positions
    from macrodiff.guidance import PhysicsGuidance, config_for

    graph = build_graph(design, reference)
    x0 = graph["cell"].pos[graph["cell"].movable].clone()
    guide = PhysicsGuidance(config_for(design.name, "full", steps=steps, lr=lr))
    before = [float(v) for v in guide.losses(graph, x0)]
    x, info = guide(graph, x0, step=19, num_steps=20)
    after = [float(v) for v in guide.losses(graph, x.detach())]
    placed = placement_from_positions(design, graph, x.detach(), reference)
    return placed, {"wa_macro_hpwl_before": before[0], "wa_macro_hpwl_after": after[0],
                    "overlap_before": before[1], "overlap_after": after[1], "switch_step": info.get("switch_step")}


def score(design, placed, seed: int) -> dict:
    """Legalize the macros, place the cells (built-in), exact HPWL."""
    from flow.placer.api import place
    from macrodiff.sampler import legalize_candidate

    c0 = time.process_time()
    legal_p, legal = legalize_candidate(design, placed)
    return {"macro_hpwl": legal["macro_hpwl"], "displacement": legal["displacement_total"],
            "final": place(design, legal_p, seed=seed).hpwl, "cpu_s": round(time.process_time() - c0, 2)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--designs", default="ibm01,ibm02,ibm03,ibm04")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    torch.set_num_threads(1)
    from flow.bookshelf.locate import load_design
    from flow.methods.base import macros_only
    from flow.placer.api import place

    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for name in a.designs.split(","):
        design = load_design(name, None)
        reference = macros_only(design, place(design, mixed=True, seed=a.seed).placement)
        rows = [{"design": name, "setting": "reference (mixed-size macros)", **score(design, reference, a.seed)}]
        for steps, lr in SETTINGS:
            placed, info = guided_from(design, reference, steps, lr)
            rows.append({"design": name, "setting": f"reference + paper guidance K={steps} eta={lr}", **info,
                         **score(design, placed, a.seed)})
        with out.open("a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
                print(json.dumps(r), flush=True)


if __name__ == "__main__":
    main()
