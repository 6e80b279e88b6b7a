"""Training data: rewired variants of designs, each with a reference macro placement, cached on disk.

One file per variant (``<out>/<design>/v0003.pt``: the graph with ``cell.pos`` = reference centres,
plus metadata), written atomically; existing files are skipped (resumable); variants are built in
parallel with a ProcessPoolExecutor. Variant 0 is the design itself, variants >= 1 are rewired.

Designs: benchmark names / .aux paths (variant 0 = the design, >= 1 rewired), or ``synthetic``:
variant i is a design made by ``flow.generate.generate_design`` with seeded random size (10-400
macros, 1,000-6,000 cells, 16-200 pads, utilization 0.5-0.85); its reference is the generator's
hidden legal placement, around which the nets were drawn (a good placement by construction).

Reference placements (``reference``) of benchmark variants:
- ``placer``: ``flow.placer.place(design, mixed=True, seed=...)``, the flow's mixed-size placer;
- ``clustered``: the flow's global placer on the clustered netlist (std cells as METIS clusters,
  macros from uniform random centres; :mod:`macrodiff.cellguide`), then the flow's macro
  legalizer: a mixed-size reference in seconds, independent of the design's own .pl;
- ``guided``: the design's own .pl macro positions refined for the rewired netlist by the physics
  guidance (HPWL + overlap, Adam) -- a fast macro-level stand-in when the placer is absent or slow;
- ``pl``: the design's own .pl macro positions unchanged;
- ``auto``: ``placer`` when ``flow.placer`` imports, else ``guided``;
- ``expert`` (expert iteration, :func:`expert_reference`): the best, by the pipeline's ``place`` proxy, of the
  variant's own reference (``placer`` for a benchmark variant, the hidden placement for a synthetic one) and
  the ``macrodiff`` pipeline's candidates with a given checkpoint: the model learns from the placements its
  own pipeline finds, and a round never makes a variant's reference worse.
"""

from __future__ import annotations

import json
import os
import time
import zlib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import torch
from torch_geometric.data import HeteroData

from flow.design import Design, Placement
from macrodiff.errors import MacroDiffError
from macrodiff.files import atomic_save, safe_load
from macrodiff.graph import build_graph, placement_from_positions
from macrodiff.rewire import rewire

REFERENCES = ("auto", "placer", "clustered", "guided", "pl", "expert")
SYNTHETIC = "synthetic"
HELD_OUT = frozenset({"ibm06"})
DATASET_FORMAT = "macrodiff-variant-2"  # plain dicts of tensors (HeteroData.to_dict), read with weights_only=True


@dataclass
class VariantTask:
    design: str
    index: int
    out: Path
    reference: str
    benchmarks: str | None
    placer_params: dict | None
    expert: dict | None = None  # reference expert: {"ckpt": path, "candidates": K}


def design_key(design: str) -> str:
    """The folder name of a design given by name or by a path to its .aux / folder."""
    p = Path(design)
    return p.stem if p.suffix == ".aux" else p.name


def variant_path(out: Path, design: str, index: int) -> Path:
    return Path(out) / design_key(design) / f"v{index:04d}.pt"


def variant_seed(design: str, index: int) -> int:
    return (zlib.crc32(design.encode()) + 7919 * index) % (2**31)


def placer_available() -> bool:
    try:
        from flow.placer import place  # noqa: F401
    except ImportError:
        return False
    return True


@lru_cache(maxsize=4)
def _load(design: str, benchmarks: str | None) -> Design:
    from flow.bookshelf.locate import load_design

    return load_design(design, benchmarks)


def guided_reference(design: Design, seed: int, steps: int = 400) -> Placement:
    """The design's .pl macro positions refined by physics guidance on its (rewired) netlist."""
    from macrodiff.guidance import GuidanceConfig, PhysicsGuidance

    g = build_graph(design)
    x0 = g["cell"].pos[g["cell"].movable]
    gen = torch.Generator().manual_seed(seed)
    x0 = x0 + 0.02 * torch.randn(x0.shape, generator=gen)
    x, _ = PhysicsGuidance(GuidanceConfig(steps=steps, lr=0.005, threshold=0.05))(g, x0)
    return placement_from_positions(design, g, x)


# the guidance settings the shipped checkpoint's `clustered` references were made with (the cell guidance's
# defaults of then): a clustered placement from the core centre
CLUSTERED_REFERENCE = {"clusters": 0, "start": "centre", "anchor": 0.05, "anchor_iterations": 300, "edge_pull": 0.01}


def clustered_reference(design: Design, seed: int) -> Placement:
    """Mixed-size placement of the clustered netlist from random macro centres, macros legalized."""
    from flow.macrolegal import legalize_macros
    from macrodiff.guidance import make_guidance
    from macrodiff.sampler import guide_from_random

    g = build_graph(design)
    out = guide_from_random(g, make_guidance(design, g, "cells", seed=seed, **CLUSTERED_REFERENCE), num_steps=1,
                            generator=torch.Generator().manual_seed(seed), record_path=False)
    placed = placement_from_positions(design, g, out.positions)
    return legalize_macros(design, placed, movable=design.macro_mask & design.movable).placement


def synthetic_design(index: int) -> tuple[Design, Placement]:
    """Synthetic variant ``index``: a generated design and its hidden legal reference placement."""
    import numpy as np

    from flow.generate import generate_design

    rng = np.random.default_rng(variant_seed(SYNTHETIC, index))
    macros = int(np.exp(rng.uniform(np.log(10), np.log(400))))
    cells = int(rng.integers(1000, 6001))
    return generate_design(cells=cells, macros=macros, pads=int(rng.integers(16, 201)),
                           utilization=float(rng.uniform(0.5, 0.85)), seed=int(rng.integers(2**31)),
                           name=f"synth{index:05d}")


@lru_cache(maxsize=2)
def _pipeline(ckpt: str):
    """The expert reference's pipeline, loaded once per worker (not once per variant)."""
    from macrodiff.sampler import MacroDiffPipeline

    return MacroDiffPipeline.from_pretrained(ckpt, "cpu")


def expert_reference(design: Design, base: Placement, seed: int, ckpt: str, candidates: int = 2
                     ) -> tuple[Placement, str, dict]:
    """Expert iteration's reference: the best by the ``place`` proxy (exact HPWL once the built-in placer
    has placed the std cells around the legalized macros) of ``base`` (a legal placement) and the best of
    the ``macrodiff`` pipeline's ``candidates`` model samples with checkpoint ``ckpt``, legalized.
    Returns (reference, ``base`` or ``macrodiff``, both scores)."""
    from macrodiff.sampler import legalize_candidate, placed_proxy

    base_score = placed_proxy(design, base, seed, None, "cpu")
    res = _pipeline(ckpt).sample(
        design, seed=seed, guidance="cells", candidates=candidates, centre_candidates=0, proxy="place",
        record_path=False)
    own = res.info["candidates"][res.info["chosen"]]["score"]
    scores = {"base_proxy": base_score, "macrodiff_proxy": own}
    if own < base_score:
        return legalize_candidate(design, res.placement)[0], "macrodiff", scores
    return base, "base", scores


def reference_placement(design: Design, seed: int, reference: str, placer_params: dict | None = None
                        ) -> tuple[Placement, str]:
    """(reference placement, name of the method that made it)."""
    if reference == "auto":
        reference = "placer" if placer_available() else "guided"
    if reference == "placer":
        from flow.placer import PlacerParams, place

        params = PlacerParams.from_dict(placer_params) if placer_params else None
        return place(design, mixed=True, seed=seed, params=params).placement, "placer"
    if reference == "clustered":
        return clustered_reference(design, seed), "clustered"
    if reference == "guided":
        return guided_reference(design, seed), "guided"
    if reference == "pl":
        return design.placement.copy(), "pl"
    raise MacroDiffError(f"reference must be one of {REFERENCES}, got {reference!r}")


def build_variant(task: VariantTask, threads: int | None = None) -> dict:
    """Build and save one variant (skipped when its file exists); returns its metadata. ``threads``: the
    placer's (a worker of several gets 1, so they do not oversubscribe the cores)."""
    from flow.placer.threads import placer_threads

    with placer_threads(threads):
        return _build_variant(task)


def _build_variant(task: VariantTask) -> dict:
    torch.set_num_threads(1)
    path = variant_path(task.out, task.design, task.index)
    if path.exists():
        return {"path": str(path), "skipped": True}
    t0 = time.perf_counter()
    seed = variant_seed(design_key(task.design), task.index)
    expert = task.reference == "expert"
    if task.design == SYNTHETIC:
        d, ref = synthetic_design(task.index)
        used = "generated"
    else:
        base = _load(task.design, task.benchmarks)
        d = base if task.index == 0 else rewire(base, seed=seed, name=f"{base.name}_rw{task.index}")
        ref, used = reference_placement(d, seed, "placer" if expert else task.reference, task.placer_params)
    extra = {}
    if expert:
        ref, won, extra = expert_reference(d, ref, seed, task.expert["ckpt"], int(task.expert.get("candidates", 2)))
        used = f"expert:{used if won == 'base' else 'macrodiff'}"
    from flow.metrics import hpwl

    graph = build_graph(d, ref)
    # an expert reference's HPWL is its proxy score (its cells are not placed)
    score = min(extra.values()) if extra else hpwl(d, ref)
    meta = {"design": task.design, "index": task.index, "seed": seed, "reference": used, **extra,
            "hpwl": score, "seconds": round(time.perf_counter() - t0, 3)}
    atomic_save({"format": DATASET_FORMAT, "graph": graph.to_dict(), "meta": meta}, path)
    return {"path": str(path), "skipped": False, **meta}


def build_dataset(designs: list[str], variants: int, out: Path, *, jobs: int = 1, reference: str = "auto",
                  benchmarks: str | None = None, placer_params: dict | None = None, expert: dict | None = None,
                  log=print) -> list[dict]:
    """Build ``variants`` variants of each design under ``out`` (resumable); writes ``out/index.json``.
    ``expert`` ({"ckpt": path, "candidates": K}) is what the ``expert`` reference samples with."""
    if variants < 1:
        raise MacroDiffError("variants must be >= 1")
    if reference not in REFERENCES:
        raise MacroDiffError(f"reference must be one of {REFERENCES}, got {reference!r}")
    if reference == "expert" and not (expert and expert.get("ckpt")):
        raise MacroDiffError("the expert reference needs a checkpoint to sample with (--ckpt)")
    if reference == "expert" and int(expert.get("candidates", 2)) < 1:
        raise MacroDiffError(f"the expert reference's candidates must be >= 1, got {expert['candidates']}")
    held = sorted({design_key(d) for d in designs} & HELD_OUT)
    if held:
        raise MacroDiffError(f"{', '.join(held)} is held out of every training set (the check that the model "
                             "does not only remember); leave it out of --designs")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [VariantTask(d, k, out, reference, benchmarks, placer_params, expert)
             for d in designs for k in range(variants)]
    results = []
    if jobs <= 1:
        for t in tasks:
            results.append(build_variant(t))
            log(f"{t.design} v{t.index}: {results[-1].get('seconds', 'cached')}")
    else:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            futs = {ex.submit(build_variant, t, 1): t for t in tasks}
            for f in as_completed(futs):
                t = futs[f]
                results.append(f.result())
                log(f"{t.design} v{t.index}: {results[-1].get('seconds', 'cached')}")
    files = sorted(str(p.relative_to(out)) for p in out.glob("*/v*.pt"))
    index = {"designs": designs, "variants": variants, "reference": reference, "files": files}
    tmp = out / ".index.json.tmp"
    tmp.write_text(json.dumps(index, indent=1))
    os.replace(tmp, out / "index.json")
    return results


def load_dataset(root: Path) -> list[HeteroData]:
    """Every cached variant graph under ``root`` (reference centres in ``cell.pos``)."""
    root = Path(root)
    files = sorted(root.glob("*/v*.pt"))
    if not files:
        raise MacroDiffError(f"{root}: no dataset files (*/v*.pt); run `macrodiff dataset build` first")
    graphs = []
    for f in files:
        obj = safe_load(f, "dataset file")
        if not isinstance(obj, dict) or obj.get("format") != DATASET_FORMAT or not isinstance(obj.get("graph"), dict):
            raise MacroDiffError(f"{f}: not a {DATASET_FORMAT} dataset file (rebuild: `macrodiff dataset build`)")
        graphs.append(HeteroData.from_dict(obj["graph"]))
    return graphs
