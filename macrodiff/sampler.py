"""The MacroDiff+ sampling pipeline (paper Algorithm 1) and the denoising-path GIF.

x_T ~ N(0, I) from a seeded generator; at every DDIM step: eps = model(G_t, t), x0-hat from eps,
x0-hat refined by physics guidance, eps replaced by the guided noise, one DDIM step. Returns the
final (guided) x0 of the movable macros in normalized centre units, and the recorded path.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch_geometric.data import HeteroData

from flow.design import Design, Placement
from macrodiff.errors import MacroDiffError
from macrodiff.graph import build_graph, placement_from_positions
from macrodiff.guidance import PhysicsGuidance
from macrodiff.model import MacroDiffModel
from macrodiff.physics import clamp_to_core
from macrodiff.scheduler import DDIMScheduler


@dataclass
class SampleOutput:
    positions: torch.Tensor  # [M, 2] normalized centres of the movable macros
    path: list[np.ndarray] = field(default_factory=list)  # guided x0-hat after each step
    times: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


@dataclass
class DesignSample:
    """What :meth:`MacroDiffPipeline.sample` returns: the chosen placement (movable macros placed as
    sampled: the flow's legalize stage reports what legalizing them costs), its graph and denoising output,
    the effective parameters and a report (every candidate's score, CPU seconds of all of them)."""

    placement: Placement
    graph: HeteroData
    output: SampleOutput
    params: dict
    info: dict
    # with ``warm_cells``: the chosen candidate's std cells where its flat guidance spread them, and the
    # density weight the flow's cell placement goes on from (CellGuidance.warm_cells)
    cells: Placement | None = None
    cells_weight: float | None = None


PROXIES = ("place", "warm", "guide_hpwl", "legal_macro_hpwl", "cells", "none")


def candidate_seed(seed: int, k: int) -> int:
    """Candidate k of a seed: k = 0 is the seed itself (one candidate reproduces a plain sample)."""
    return int(seed) if k == 0 else int(np.random.SeedSequence([int(seed), k]).generate_state(1)[0] >> 1)


def legalize_candidate(design: Design, placed: Placement) -> tuple[Placement, dict]:
    """The candidate's macros legalized by the flow's macro legalizer, and what that cost."""
    from flow.macrolegal import legalize_macros
    from flow.metrics import macro_hpwl

    overlap = macro_overlap_pct(design, placed)
    lg = legalize_macros(design, placed)
    return lg.placement, {"macro_hpwl": macro_hpwl(design, lg.placement), "overlap_pct_before": overlap,
                          "displacement_total": float(lg.displacement_total),
                          "displacement_max": float(lg.displacement_max), "moved": int(lg.moved)}


# The proxies' global placement: a 100x higher initial density weight (the cells leave the centre clump
# about 100 iterations sooner) and a stop at overflow 0.2. Candidates of ICCAD04 ibm04 / ibm06 (3 seeds x 4
# candidates each, 1,000-iteration guidance, every candidate also placed by the flow, 2026-12-24,
# benchmarks/results/README.md): the pick of a pair agreed with the former proxy's (weight 8e-5, stop 0.1)
# in 16 of 18 / 12 of 12 pairs, the picked candidates' final HPWL 0.07 % / 0 % above it, at 72 % / 71 % of
# its CPU. Halving the bins as well (128 x 128) cost 0.20 % / 0.09 % for 56 %.
PROXY_DENSITY_WEIGHT = 8e-3
PROXY_STOP_OVERFLOW = 0.2


def proxy_params(placer_params):
    """The proxies' placer settings, cheaper than the flow's: global placement from a higher density weight
    stopped at overflow 0.2, one legalization order, no detailed placement (the user's ``placer_params``
    otherwise)."""
    from dataclasses import replace

    from flow.placer.params import PlacerParams

    base = placer_params or PlacerParams()
    return replace(base, detailed=False, lg_order="center", stop_overflow=max(base.stop_overflow, PROXY_STOP_OVERFLOW),
                   density_weight=max(base.density_weight, PROXY_DENSITY_WEIGHT))


def placed_proxy(design: Design, legal: Placement, seed: int, placer_params, device) -> float:
    """Exact HPWL once the built-in placer has placed and legalized the std cells around the legal
    macros (:func:`proxy_params`): what the flow's place stage will find, less its last few percent."""
    from flow.placer.api import place

    return place(design, legal, seed=seed, device=str(device), params=proxy_params(placer_params)).hpwl


def warm_proxy(design: Design, legal: Placement, guide, seed: int, placer_params, device) -> float:
    """Exact HPWL once the std cells, started where the candidate's flat guidance spread them, are placed
    on around the legal macros and legalized: the flow's place stage for a ``warm_cells`` sample (the
    cells' leg of mixed-size mode from the guidance's density weight, the flow's stop overflow), less its
    detailed placement and with one legalization order."""
    from dataclasses import replace

    from flow.placer.api import place
    from flow.placer.params import PlacerParams

    if getattr(guide, "placer", None) is None or getattr(guide, "clustered", None) is not None:
        raise MacroDiffError("the warm proxy needs the flat cell guidance (guidance cells, clusters -1)")
    params = replace(placer_params or PlacerParams(), detailed=False, lg_order="center")
    cells, weight = guide.warm_cells(legal)
    return place(design, cells, seed=seed, device=str(device), params=params, warm_weight=weight).hpwl


def macro_overlap_pct(design: Design, placement: Placement) -> float:
    """Pairwise overlap area among the macros (movable and fixed), in % of the core area."""
    from macrodiff.physics import overlap_area

    g = build_graph(design, placement)
    return 100.0 * float(overlap_area(g, g["cell"].pos.double())) / 4.0


class MacroDiffPipeline:
    """model + scheduler (none: the guidance alone from random centres); ``from_pretrained`` loads a
    checkpoint, :meth:`sample` places the macros of one design (best of ``candidates``), ``__call__``
    runs the denoising loop on one graph."""

    def __init__(self, model: MacroDiffModel | None, scheduler: DDIMScheduler | None,
                 guidance: PhysicsGuidance | None = None, *, checkpoint: dict | None = None,
                 device: torch.device | None = None):
        self.model = model.eval() if model is not None else None
        self.scheduler = scheduler
        self.guidance = guidance
        self.checkpoint = checkpoint or {}
        self.ckpt_path: Path | None = None
        self.device = device or (next(model.parameters()).device if model is not None else torch.device("cpu"))

    @classmethod
    def from_pretrained(cls, ckpt: str | Path | None, device: str | torch.device | None = None
                        ) -> MacroDiffPipeline:
        """The pipeline of a checkpoint file (None: no model, the guidance alone) on ``device``
        (default: CUDA when available)."""
        from macrodiff.checkpoint import default_device, load_checkpoint

        dev = default_device(None if device is None else str(device))
        if ckpt is None:
            return cls(None, None, device=dev)
        model, sched, ck = load_checkpoint(Path(ckpt), dev)
        pipe = cls(model, sched, checkpoint=ck, device=dev)
        pipe.ckpt_path = Path(ckpt)
        return pipe

    def sample(self, design: Design, *, seed: int = 0, guidance: str = "cells", guidance_options: dict | None = None,
               steps: int = 20, candidates: int = 1, proxy: str = "place", placer_params=None,
               centre_candidates: int = 0, screen_iterations: int = 0, record_path: bool = True,
               warm_cells: bool = False) -> DesignSample:
        """Macro positions of ``design``: ``candidates`` samples (model + guidance, or the guidance alone),
        each ranked by ``proxy`` (``legal_macro_hpwl``: the macro-level HPWL of its macros once legalized;
        ``place``: the exact HPWL once the built-in placer has placed and legalized the cells around them
        (:func:`placed_proxy`); ``cells``: the HPWL of the clustered netlist placed around them;
        ``none``: the first), the best returned as sampled (the first of equal scores). Every candidate's
        CPU counts. The first ``centre_candidates`` of them start at the core centre without the model (cell
        guidance's ``start`` centre, no pull): a hedge for the designs where the model's start is the worse
        one. Candidate 0 keeps the seed itself, so with warm cells and the built-in placer that hedge is the
        flow's mixed-size run of the same seed, step for step.
        ``screen_iterations`` > 0 (cell guidance only): successive halving. Every candidate's placement stops
        there and is scored there (``guide_hpwl``: the placer's own wirelength then, free); only the best goes
        on to the guidance's ``max_iterations`` (:meth:`CellGuidance.continue_to`). ``warm_cells`` (the flat
        cell guidance only): the result carries the chosen candidate's std cells and density weight too,
        for the flow's cell placement to go on from."""

        if candidates < 1:
            raise MacroDiffError(f"candidates must be >= 1, got {candidates}")
        if proxy not in PROXIES:
            raise MacroDiffError(f"proxy must be one of {PROXIES}, got {proxy!r}")
        if not 0 <= centre_candidates <= candidates:
            raise MacroDiffError(f"centre_candidates must be in [0, candidates], got {centre_candidates}")
        options = {k: v for k, v in (guidance_options or {}).items() if v is not None}
        screening = screen_iterations > 0 and guidance == "cells"
        full_iterations = self.check_screen(screen_iterations, options, guidance, proxy)
        if screening:
            options["max_iterations"] = screen_iterations
        centre = {**options, "anchor": 0.0, "start": "centre"}  # no sample to start at or pull toward
        if self.model is None and guidance == "cells":
            options = {"anchor": 0.0, "start": "centre", **options}
        c0 = time.process_time()
        best, rows = None, []
        for k in range(candidates):
            ck0 = time.process_time()
            sk = candidate_seed(seed, k)
            from_centre = guidance == "cells" and k < centre_candidates
            use_model = self.model is not None and not from_centre
            placed, out, graph, guide = self.candidate(design, seed=sk, guidance=guidance,
                                                       options=centre if from_centre else options,
                                                       use_model=use_model, steps=steps,
                                                       placer_params=placer_params, record_path=record_path)
            row = {"candidate": k, "seed": sk, "model": use_model, **getattr(guide, "summary", {})}
            score = float(k)
            if proxy != "none":  # scored legalized; returned as sampled (the flow legalizes it)
                legal_p, legal = legalize_candidate(design, placed)
                row["legalization"] = legal
                score = legal["macro_hpwl"]
                if proxy == "cells":
                    score = row["cells_hpwl"] = guide.cells_proxy(legal_p)
                elif proxy == "place":
                    score = row["placed_hpwl"] = placed_proxy(design, legal_p, sk, placer_params, self.device)
                elif proxy == "warm":
                    score = row["warm_hpwl"] = warm_proxy(design, legal_p, guide, sk, placer_params, self.device)
                elif proxy == "guide_hpwl":
                    score = row["guide_hpwl"] = guide.placer.hpwl
            row.update(score=score, cpu_s=round(time.process_time() - ck0, 3))
            rows.append(row)
            if best is None or score < best[0]:
                best = (score, placed, out, graph, guide, k)
        score, placed, out, graph, guide, k = best
        if screening:  # the chosen candidate goes on from where the screen stopped it
            ck0 = time.process_time()
            x = guide.continue_to(full_iterations, out.positions)
            out.positions = x.detach().cpu()
            placed = placement_from_positions(design, graph, out.positions, orient_n=guide.macros_in_n)
            rows[k].update(continued=guide.summary, continued_cpu_s=round(time.process_time() - ck0, 3))
        params = {"seed": int(seed), "ddim_steps": steps, "guidance_mode": guidance, "candidates": candidates,
                  "centre_candidates": centre_candidates, "screen_iterations": screen_iterations if screening else 0,
                  "proxy": proxy, "guidance": guide.config.to_dict(), "model": self.model_config(),
                  "ckpt": str(self.ckpt_path) if self.ckpt_path else None, "device": str(self.device)}
        cells, weight = None, None
        if warm_cells:
            if getattr(guide, "clustered", True) is not None:
                raise MacroDiffError("warm_cells needs the flat cell guidance (guidance cells, clusters -1)")
            cells, weight = guide.warm_cells(placed)
        params["warm_cells"] = bool(warm_cells)
        info = {"chosen": k, "candidates": rows, "cpu_seconds_all": round(time.process_time() - c0, 3),
                "times": {key: round(v, 3) for key, v in out.times.items()}, "model": self.model is not None,
                "ckpt_step": self.checkpoint.get("step")}
        return DesignSample(placed, graph, out, params, info, cells, weight)

    @staticmethod
    def check_screen(screen_iterations: int, options: dict, guidance: str, proxy: str) -> int:
        """The guidance's full iteration count a screen stops short of; refuses what cannot be screened."""
        from macrodiff.cellguide import CellGuidanceConfig

        if proxy == "guide_hpwl" and guidance != "cells":
            raise MacroDiffError("the guide_hpwl proxy needs the cell guidance (its placer's wirelength)")
        if guidance != "cells" or screen_iterations <= 0:
            full = CellGuidanceConfig.max_iterations  # unused: nothing is screened
        else:  # the cell guidance's settings, checked (types, unknown keys) as the guidance will check them
            cfg = CellGuidanceConfig.from_dict(options)
            full = cfg.max_iterations
            if screen_iterations > 0 and cfg.clusters >= 0:
                raise MacroDiffError("screen_iterations needs the flat cell guidance (clusters -1)")
        if screen_iterations < 0 or (screen_iterations > 0 and guidance == "cells" and screen_iterations >= full):
            raise MacroDiffError(f"screen_iterations must be 0 (off) or in [1, max_iterations {full}), "
                                 f"got {screen_iterations}")
        return full

    def candidate(self, design: Design, *, seed: int, guidance: str, options: dict, use_model: bool, steps: int,
                  placer_params=None, record_path: bool = False):
        """One candidate: (placement as sampled, output, graph, its guidance) from seed ``seed``, with the
        model (``use_model``) or the guidance alone."""
        from macrodiff.guidance import make_guidance

        torch.manual_seed(seed)
        guides = []

        def factory(graph):
            g = make_guidance(design, graph, guidance, seed=seed, device=str(self.device),
                              placer_params=placer_params, **options)
            guides.append(g)
            return g

        placed, out, graph = sample_design(design, self if use_model else None, seed=seed, num_inference_steps=steps,
                                           guidance_factory=factory, record_path=record_path)
        return placed, out, graph, guides[0]

    def model_config(self) -> dict | None:
        return self.checkpoint.get("config", {}).get("model") if self.checkpoint else None

    @staticmethod
    def check_inputs(data: HeteroData, num_inference_steps: int) -> None:
        if not isinstance(data, HeteroData) or "cell" not in data.node_types:
            raise MacroDiffError("sampler input must be a MacroDiff+ HeteroData graph (see macrodiff.graph)")
        if int(data["cell"].movable.sum()) == 0:
            raise MacroDiffError(f"{getattr(data, 'name', 'graph')}: no movable macros to sample")
        if num_inference_steps < 1:
            raise MacroDiffError("num_inference_steps must be >= 1")

    @torch.no_grad()
    def __call__(self, data: HeteroData, *, num_inference_steps: int = 20, generator: torch.Generator | None = None,
                 eta: float = 0.0, record_path: bool = True, guidance=None) -> SampleOutput:
        """One sample; ``guidance`` (e.g. a per-design one) replaces the pipeline's for this call."""
        self.check_inputs(data, num_inference_steps)
        guidance = self.guidance if guidance is None else guidance
        if self.model is None:
            raise MacroDiffError("this pipeline has no model: sample() runs the guidance alone")
        dev = next(self.model.parameters()).device
        data = data.to(dev)
        sched = self.scheduler
        sched.set_timesteps(num_inference_steps)
        m = int(data["cell"].movable.sum())
        x = torch.randn((m, 2), generator=generator).to(dev)
        t_model = t_guide = 0.0
        path: list[np.ndarray] = []
        switches = []
        x0 = x
        for i, t in enumerate(sched.timesteps.tolist()):
            t0 = time.perf_counter()
            eps = self.model(data, x, torch.tensor([t], device=dev))
            x0 = sched.pred_original(x, eps, t).clamp(-1.0, 1.0)
            t1 = time.perf_counter()
            if guidance is not None:
                x0, gi = guidance(data, x0, step=i, num_steps=num_inference_steps)
                switches.append(gi.get("switch_step"))
            else:
                x0 = clamp_to_core(data, x0)
            t_guide += time.perf_counter() - t1
            t_model += t1 - t0
            x, x0 = sched.step(eps, t, x, eta=eta, generator=generator, x0=x0)
            if record_path:
                path.append(x0.detach().cpu().numpy().copy())
        return SampleOutput(x0.detach().cpu(), path, {"model_s": t_model, "guidance_s": t_guide},
                            {"steps": num_inference_steps, "guidance_switch_steps": switches})


def guide_from_random(data: HeteroData, guidance, *, num_steps: int = 20, generator: torch.Generator | None = None,
                      record_path: bool = True) -> SampleOutput:
    """The guidance alone, no model: uniform random centres in the core, then ``num_steps`` guidance
    calls on the previous result, with the schedule of a sampling run of as many DDIM steps."""
    MacroDiffPipeline.check_inputs(data, num_steps)
    m = int(data["cell"].movable.sum())
    x0 = clamp_to_core(data, torch.rand((m, 2), generator=generator) * 2.0 - 1.0)
    t0 = time.perf_counter()
    path = []
    for i in range(num_steps):
        x0, _ = guidance(data, x0, step=i, num_steps=num_steps)
        if record_path:
            path.append(x0.detach().cpu().numpy().copy())
    return SampleOutput(x0.detach().cpu(), path, {"model_s": 0.0, "guidance_s": time.perf_counter() - t0},
                        {"steps": num_steps, "model": None})


def sample_design(design: Design, pipeline: MacroDiffPipeline | None, *, seed: int = 0,
                  num_inference_steps: int = 20, placement: Placement | None = None,
                  guidance_factory=None, record_path: bool = True) -> tuple[Placement, SampleOutput, HeteroData]:
    """Sample the movable macros of ``design``; returns (placement, output, graph).

    ``guidance_factory(graph)`` builds a per-design guidance that replaces the pipeline's; with no
    pipeline (no model) the guidance runs alone from random centres (:func:`guide_from_random`).
    """
    t0 = time.perf_counter()
    graph = build_graph(design, placement)
    gen = torch.Generator().manual_seed(int(seed))
    guidance = guidance_factory(graph) if guidance_factory is not None else None
    if pipeline is None:
        if guidance is None:
            raise MacroDiffError("guidance alone needs a guidance")
        out = guide_from_random(graph, guidance, num_steps=num_inference_steps, generator=gen,
                                record_path=record_path)
    else:
        out = pipeline(graph, num_inference_steps=num_inference_steps, generator=gen, guidance=guidance,
                       record_path=record_path)
    out.times["setup_s"] = round(time.perf_counter() - t0 - sum(out.times.values()), 3)
    orient_n = bool(getattr(guidance, "macros_in_n", False))  # a flat placement optimised them in N
    placed = placement_from_positions(design, graph, out.positions, placement, orient_n=orient_n)
    out.times["total_s"] = time.perf_counter() - t0
    return placed, out, graph


def save_gif(graph: HeteroData, path_steps: list[np.ndarray], out: Path, fps: int = 4) -> Path:
    """An animated GIF of the denoising path (macro boxes in the normalized core, pads as dots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    if not path_steps:
        raise MacroDiffError("no recorded denoising path to animate")
    c = graph["cell"]
    mov = c.movable.numpy()
    size = c.size.numpy()[mov]
    pads = c.pos.numpy()[~c.is_macro.numpy()]
    fig, ax = plt.subplots(figsize=(5, 5))

    def draw(k: int):
        ax.clear()
        ax.set_xlim(-1.05, 1.05)
        ax.set_ylim(-1.05, 1.05)
        ax.set_aspect("equal")
        ax.add_patch(Rectangle((-1, -1), 2, 2, fill=False, lw=1.0, color="k"))
        p = path_steps[k]
        boxes = [Rectangle((x - w / 2, y - h / 2), w, h) for (x, y), (w, h) in zip(p, size, strict=True)]
        ax.add_collection(PatchCollection(boxes, facecolor="tab:blue", edgecolor="navy", alpha=0.45, lw=0.4))
        if len(pads):
            ax.scatter(pads[:, 0], pads[:, 1], s=2, c="tab:red")
        ax.set_title(f"{getattr(graph, 'name', '')}  step {k + 1}/{len(path_steps)}")
        return []

    anim = FuncAnimation(fig, draw, frames=len(path_steps), blit=False)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp.gif")
    anim.save(tmp, writer=PillowWriter(fps=fps))
    plt.close(fig)
    tmp.replace(out)
    return out
