"""The flow's ``macrodiff`` method: sample macros with a checkpoint (default: the shipped one).

Options: ``ckpt`` (path), ``guidance`` (full|overlap|none), ``guidance_steps`` (K), ``guidance_lr`` (eta),
``steps`` (DDIM steps, 20), ``gif`` (true: write ``macrodiff_path.gif`` in the work folder). Other
keys the flow passes (e.g. ``coords``, ``pads``) are ignored and listed in ``info``.
"""

from __future__ import annotations

import time
from pathlib import Path

from flow.design import Design
from flow.methods.base import MethodResult, macros_only

DEFAULT_CKPT = Path(__file__).parent / "checkpoints" / "default.pt"
KNOWN = {"ckpt", "guidance", "guidance_steps", "guidance_lr", "steps", "gif"}


def resolve_device(device: str | None) -> str:
    import torch

    if device in (None, "", "auto"):
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


class MacroDiffMethod:
    name = "macrodiff"

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        import torch

        from macrodiff.guidance import PhysicsGuidance, config_for
        from macrodiff.sampler import MacroDiffPipeline, sample_design, save_gif
        from macrodiff.train import default_device, load_checkpoint

        t0 = time.perf_counter()
        opts = dict(options or {})
        ckpt = Path(opts.get("ckpt") or DEFAULT_CKPT)
        dev = default_device(resolve_device(device))
        torch.manual_seed(int(seed))
        model, sched, ck = load_checkpoint(ckpt, dev)
        gcfg = config_for(design.name, opts.get("guidance", "full"), steps=opts.get("guidance_steps"),
                          lr=opts.get("guidance_lr"))
        pipe = MacroDiffPipeline(model, sched, PhysicsGuidance(gcfg))
        placed, out, graph = sample_design(design, pipe, seed=seed, num_inference_steps=int(opts.get("steps", 20)))
        placed = macros_only(design, placed)
        info = {"macros": int(graph["cell"].movable.sum()), "ckpt_step": ck.get("step"),
                "times": {k: round(v, 3) for k, v in out.times.items()},
                "ignored_options": sorted(set(opts) - KNOWN)}
        if opts.get("gif"):
            work_dir = Path(work_dir)
            info["gif"] = str(save_gif(graph, out.path, work_dir / "macrodiff_path.gif"))
        info["seconds"] = round(time.perf_counter() - t0, 3)
        params = {"ckpt": str(ckpt), "seed": int(seed), "device": str(dev), "ddim_steps": int(opts.get("steps", 20)),
                  "guidance": gcfg.to_dict(), "model": ck["config"]["model"]}
        return MethodResult(placed, params, info)
