"""How well each cheap score picks MacroDiff+'s best candidate (issue 21: best-of-K within 4x CPU).

For every seed, ``--candidates`` candidates of the ``macrodiff`` pipeline (the first ``--centre`` from the
core centre without the model, as the method draws them; files before 2026-12-25 had them last), each
scored by: the legalized macros' HPWL, the macro legalizer's displacement, the ``place`` proxy (cells placed
again from the centre; ``place_fast``: the same with ``--fast-params`` on top), the ``warm`` proxy (the
candidate's own cells placed on around the legal macros), and, as the truth, the flow's whole cell
placement around its legalized macros (what the place stage does; ``final_warm``: the same going on from the
candidate's own spread cells, the method's ``warm_cells``). CPU seconds of each. One JSON line per
candidate, appended (a rerun skips what is done).

    python benchmarks/candidate_screen.py --design ibm06 --seeds 0,1,2,3,4 --out runs/screen/ibm06.jsonl
    python benchmarks/candidate_screen.py --report runs/screen/ibm06.jsonl   # what each score picks
    python benchmarks/candidate_screen.py --design ibm04 --candidates 2 --scores warm,place,final_warm \
        --out runs/screen/ibm04_warm.jsonl                                   # the truth of warm_cells
    python benchmarks/candidate_screen.py --report runs/screen/ibm04_warm.jsonl --truth final_warm
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

SCORES = ("macro_hpwl", "displacement", "warm", "place", "place_fast", "screen_wa_hpwl", "converged_wa_hpwl",
          "converged_hpwl", "converged_legal_hpwl", "final", "final_warm")


def report(paths: list[str], truth: str = "final") -> None:
    """Per file and seed group: the mean final HPWL (column ``truth``) of the candidate each score picks,
    and its CPU."""
    import pandas as pd

    df = pd.concat([pd.read_json(p, lines=True).assign(file=Path(p).stem) for p in paths], ignore_index=True)
    for (name, design, its), g in df.groupby(["file", "design", "max_iterations"]):
        seeds = g.groupby("seed")
        scores = [s for s in SCORES if s in g and g[s].notna().all()]
        picks = {s: seeds.apply(lambda c, s=s: c.loc[c[s].idxmin(), truth]).mean() for s in scores}
        model = g[g.model].groupby("seed")[truth].mean().mean()
        print(f"{name}: {design} max_iterations {its} ({int(g.model.sum())} model candidates): {len(seeds)} seeds of "
              f"{int(seeds.size().max())} candidates; "
              f"mean {truth} of the pick by " + ", ".join(f"{s} {v / 1e6:.4f}" for s, v in picks.items()) +
              f"; a model candidate's mean {model / 1e6:.4f}; CPU s a candidate: " +
              ", ".join(f"{c[:-4]} {g[c].mean():.1f}" for c in g.columns if c.endswith("_cpu") and g[c].notna().all()))


def converged_scores(design, guide, legal_p) -> dict:
    """Free scores of a candidate whose placement went on to the end: the placer's WA wirelength, the exact
    HPWL of its least-overflow iterate, and the same with the macros legalized (cells where they were)."""
    from flow.metrics import hpwl

    res = guide.placer.result()
    macros = design.macro_mask & design.movable
    q = guide.placed_cells(legal_p)  # the legal macros among the iterate's cells
    p = q.copy()
    mov_macros = ~design.cell_mask[res.mov_idx]
    p.x[res.mov_idx[mov_macros]], p.y[res.mov_idx[mov_macros]] = res.x[mov_macros], res.y[mov_macros]
    p.orient[macros] = 0
    return {"converged_wa_hpwl": guide.placer.hpwl, "converged_hpwl": hpwl(design, p),
            "converged_legal_hpwl": hpwl(design, q)}


def _json_option(ap: argparse.ArgumentParser, name: str, text: str) -> dict:
    """The JSON object of option ``name``; a usage error (not a traceback) when it is not one."""
    try:
        value = json.loads(text)
    except ValueError as exc:
        ap.error(f"{name}: not JSON ({exc})")
    if not isinstance(value, dict):
        ap.error(f"{name}: expected a JSON object, got {text!r}")
    return value


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--report", nargs="+", default=None, help="JSON-lines files of earlier runs: the table")
    ap.add_argument("--design")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--candidates", type=int, default=4)
    ap.add_argument("--centre", type=int, default=1)
    ap.add_argument("--max-iterations", type=int, default=1000, help="the guidance leg's cap")
    ap.add_argument("--continue-to", type=int, default=0,
                    help="successive halving's data: after the scores at --max-iterations, the candidate's "
                         "placement goes on to this many iterations and 'final' is that placement's")
    ap.add_argument("--scores", default="warm,place,final",
                    help="the costly scores to compute, of warm, place, place_fast, final, final_warm (empty: none)")
    ap.add_argument("--truth", default="final", help="the report's truth column (final or final_warm)")
    ap.add_argument("--fast-params", default='{"bins_x": 128, "bins_y": 128}',
                    help="placer parameters (JSON) of the place_fast score: the place proxy's with these on top")
    ap.add_argument("--final-from", default=None,
                    help="an earlier run's JSON lines: its 'final' of the same seed and candidate is reused "
                         "(the placements are deterministic), not placed again")
    ap.add_argument("--guide-options", default="{}", help="cell guidance keys (JSON) of every candidate")
    ap.add_argument("--guide-placer-params", default="{}", help="placer parameters (JSON) of every guidance leg")
    ap.add_argument("--ckpt", default=None)
    ap.add_argument("--no-model", action="store_true",
                    help="the candidates that are not from the centre start at uniform random macros instead of "
                         "the model's sample (the control of the model's arrangement)")
    ap.add_argument("--out")
    a = ap.parse_args()
    if a.report:
        return report(a.report, a.truth)
    if not a.design or not a.out:
        ap.error("--design and --out (or --report)")
    torch.set_num_threads(1)
    from flow.bookshelf.locate import load_design
    from flow.placer.api import place
    from macrodiff.graph import placement_from_positions
    from macrodiff.method import DEFAULT_CKPT
    from macrodiff.sampler import MacroDiffPipeline, candidate_seed, legalize_candidate, placed_proxy, warm_proxy

    design = load_design(a.design, None)
    pipe = MacroDiffPipeline.from_pretrained(a.ckpt or DEFAULT_CKPT, "cpu")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = {(r["seed"], r["candidate"], r["max_iterations"]) for r in map(json.loads, out.open())} \
        if out.exists() else set()
    reuse = {}
    if a.final_from:
        reuse = {(r["seed"], r["candidate"]): (r["final"], r["final_cpu"])
                 for r in map(json.loads, Path(a.final_from).open())}
    costly = set(filter(None, a.scores.split(",")))
    from flow.errors import FlowError
    from flow.placer.params import PlacerParams

    try:
        guide_pp, fast = (PlacerParams.from_dict(_json_option(ap, name, text))
                          for name, text in (("--guide-placer-params", a.guide_placer_params),
                                             ("--fast-params", a.fast_params)))
    except FlowError as exc:
        ap.error(str(exc))
    guide_options = _json_option(ap, "--guide-options", a.guide_options)
    for seed in (int(s) for s in a.seeds.split(",")):
        for k in range(a.candidates):
            if (seed, k, a.max_iterations) in done:
                continue
            from_centre = k < a.centre
            opts = {"max_iterations": a.max_iterations, **guide_options,
                    **({"anchor": 0.0, "start": "centre"} if from_centre else {})}
            use_model = not (from_centre or a.no_model)
            sk = candidate_seed(seed, k)
            c0 = time.process_time()
            placed, _, graph, guide = pipe.candidate(design, seed=sk, guidance="cells", options=opts,
                                                 use_model=use_model, steps=20, placer_params=guide_pp)
            row = {"design": design.name, "seed": seed, "candidate": k, "model": use_model,
                   "max_iterations": a.max_iterations, "iterations": guide.placer.iterations,
                   "overflow": round(guide.placer.overflow, 4), "guide_cpu": time.process_time() - c0}
            c0 = time.process_time()
            legal_p, legal = legalize_candidate(design, placed)
            row.update(macro_hpwl=legal["macro_hpwl"], displacement=legal["displacement_total"],
                       legalize_cpu=time.process_time() - c0)
            if "warm" in costly:
                c0 = time.process_time()
                row["warm"] = warm_proxy(design, legal_p, guide, sk, None, "cpu")
                row["warm_cpu"] = time.process_time() - c0
            if "place" in costly:
                c0 = time.process_time()
                row["place"] = placed_proxy(design, legal_p, sk, None, "cpu")
                row["place_cpu"] = time.process_time() - c0
            if "place_fast" in costly:
                c0 = time.process_time()
                row["place_fast"] = placed_proxy(design, legal_p, sk, fast, "cpu")
                row["place_fast_cpu"] = time.process_time() - c0
            if a.continue_to > a.max_iterations:
                row["screen_wa_hpwl"] = guide.placer.hpwl
                c0 = time.process_time()
                guide.placer.run(a.continue_to - guide.placer.iterations)
                c = guide.least_overflow_centres()
                placed = placement_from_positions(design, graph, guide.from_core(c[0], c[1], torch.zeros(1)),
                                                  orient_n=True)
                legal_p, _ = legalize_candidate(design, placed)
                row.update(continued_cpu=time.process_time() - c0, continued_overflow=round(guide.placer.overflow, 4),
                           continued_iterations=guide.placer.iterations, **converged_scores(design, guide, legal_p))
            if (seed, k) in reuse:
                row["final"], row["final_cpu"] = reuse[(seed, k)]
                row["final_reused"] = True
            elif "final" in costly:
                c0 = time.process_time()
                row["final"] = place(design, legal_p, seed=seed).hpwl
                row["final_cpu"] = time.process_time() - c0
            if "final_warm" in costly:
                c0 = time.process_time()
                cells, weight = guide.warm_cells(legal_p)
                row["final_warm"] = place(design, cells, seed=seed, warm_weight=weight).hpwl
                row["final_warm_cpu"] = time.process_time() - c0
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()}), flush=True)


if __name__ == "__main__":
    main()
