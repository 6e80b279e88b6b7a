"""The flow's MacroDiff+ methods: sample macros with a checkpoint (default: the shipped one).

``macrodiff`` is the product's configuration (cell-aware guidance, ``cells``, checkpoint
``checkpoints/default.pt``); ``macrodiff-paper`` the paper-faithful one (the paper's guidance ``full``
and the paper's architecture, ``checkpoints/paper.pt``); ``guidance-only`` the default guidance alone,
no model and so no sample to pull the macros toward (``anchor`` 0): the clustered mixed-size placement
from the core centre, so the model's own share is visible.
Options: ``ckpt`` (path), ``guidance`` (cells|macro|full|overlap|none), ``guidance_steps`` (K),
``guidance_lr`` (eta), ``steps`` (DDIM steps, 20), ``gif`` (true: write ``macrodiff_path.gif`` in
the work folder). Other keys the flow passes (e.g. ``coords``, ``pads``) are ignored and listed in
``info``.
"""

from __future__ import annotations

import time
from pathlib import Path

from flow.design import Design
from flow.methods.base import MethodResult, macros_only

DEFAULT_CKPT = Path(__file__).parent / "checkpoints" / "default.pt"
PAPER_CKPT = Path(__file__).parent / "checkpoints" / "paper.pt"  # the paper's architecture (see checkpoints/README)
KNOWN = {"ckpt", "guidance", "guidance_steps", "guidance_lr", "steps", "gif"}


def resolve_device(device: str | None) -> str:
    import torch

    if device in (None, "", "auto"):
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


class MacroDiffMethod:
    name = "macrodiff"
    guidance = "cells"
    use_model = True
    default_ckpt = DEFAULT_CKPT
    guidance_defaults: dict = {}  # settings of this method's guidance (the user's options win)

    @property
    def input_files(self) -> list[Path]:
        """Files the flow hashes as inputs of the sample stage: a new default checkpoint reruns it."""
        return [self.default_ckpt] if self.use_model and self.default_ckpt.is_file() else []

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        import torch

        from macrodiff.guidance import make_guidance
        from macrodiff.sampler import MacroDiffPipeline, sample_design, save_gif
        from macrodiff.train import default_device, load_checkpoint

        t0, c0 = time.perf_counter(), time.process_time()
        opts = dict(options or {})
        ckpt = Path(opts.get("ckpt") or self.default_ckpt)
        dev = default_device(resolve_device(device))
        torch.manual_seed(int(seed))
        mode = opts.get("guidance", self.guidance)
        steps = int(opts.get("steps", 20))
        pipe, ck = None, {}
        if self.use_model:
            model, sched, ck = load_checkpoint(ckpt, dev)
            pipe = MacroDiffPipeline(model, sched)
        guides = []

        def factory(graph):
            settings = self.guidance_defaults if mode == "cells" else {}
            g = make_guidance(design, graph, mode, seed=int(seed), device=str(dev),
                              **{**settings, **guidance_overrides(mode, opts)})
            guides.append(g)
            return g

        placed, out, graph = sample_design(design, pipe, seed=seed, num_inference_steps=steps,
                                           guidance_factory=factory)
        placed = macros_only(design, placed)
        info = {"macros": int(graph["cell"].movable.sum()), "ckpt_step": ck.get("step"), "model": self.use_model,
                "times": {k: round(v, 3) for k, v in out.times.items()},
                "ignored_options": sorted(set(opts) - KNOWN)}
        if opts.get("gif"):
            work_dir = Path(work_dir)
            info["gif"] = str(save_gif(graph, out.path, work_dir / "macrodiff_path.gif"))
        info["seconds"] = round(time.perf_counter() - t0, 3)
        info["cpu_seconds"] = round(time.process_time() - c0, 3)
        params = {"ckpt": str(ckpt) if self.use_model else None, "seed": int(seed), "device": str(dev),
                  "ddim_steps": steps, "guidance_mode": mode, "guidance": guides[0].config.to_dict(),
                  "model": ck["config"]["model"] if ck else None}
        return MethodResult(placed, params, info)


def guidance_overrides(mode: str, opts: dict) -> dict:
    """The guidance settings a user may override (``guidance_steps`` means placer iterations per DDIM
    step for ``cells``, Adam steps K otherwise)."""
    if mode == "cells":
        if opts.get("guidance_lr") is not None:
            from macrodiff.errors import MacroDiffError

            raise MacroDiffError("cells guidance has no learning rate (the placer's Nesterov picks its steps)")
        return {"iterations_per_step": opts.get("guidance_steps")}
    return {"steps": opts.get("guidance_steps"), "lr": opts.get("guidance_lr")}


class MacroDiffPaperMethod(MacroDiffMethod):
    name = "macrodiff-paper"
    guidance = "full"
    default_ckpt = PAPER_CKPT


class GuidanceOnlyMethod(MacroDiffMethod):
    name = "guidance-only"
    use_model = False
    guidance_defaults = {"anchor": 0.0}  # no model, no sample to pull toward
