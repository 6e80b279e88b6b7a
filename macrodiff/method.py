"""The flow's MacroDiff+ methods: sample macros with a checkpoint (default: the shipped one).

``macrodiff`` is the product's configuration: the cell-aware guidance (``cells``: one mixed-size placement
of the flat netlist warm-started at the model's sample), best of ``candidates`` (2), the first candidate a
hedge from the core centre without the model (``centre_candidates`` 1), checkpoint
``checkpoints/default.pt``; with a cell placer that takes a warm start (the built-in one) the chosen
candidate's spread std cells go to the flow's place stage too (``warm_cells``, on by default), which goes on
from them as mixed-size placement's cells' leg does, and the candidates are ranked by the ``warm`` proxy
(that placement less detailed placement), else by the ``place`` proxy (cells placed again from the
centre); ``macrodiff-paper`` the paper-faithful one (the paper's guidance ``full`` and architecture,
``checkpoints/paper.pt``, one candidate); ``guidance-only`` the same placement from the core centre with no
model, best of 2 at the same CPU, so the model's own share is visible.
Options: ``ckpt`` (path), ``guidance`` (cells|macro|full|overlap|none), ``guidance_steps`` (K),
``guidance_lr`` (eta), ``steps`` (DDIM steps, 20), ``candidates``, ``centre_candidates``, ``proxy``,
``gif`` (true: write ``macrodiff_path.gif`` in the work folder), ``warm_cells`` (true/false), and any
cell-guidance key (:class:`macrodiff.cellguide.CellGuidanceConfig`). Other keys the flow passes (e.g.
``coords``, ``pads``) are ignored and listed in ``info``.
"""

from __future__ import annotations

import time
from pathlib import Path

from flow.design import Design
from flow.methods.base import MethodResult, macros_only

DEFAULT_CKPT = Path(__file__).parent / "checkpoints" / "default.pt"
PAPER_CKPT = Path(__file__).parent / "checkpoints" / "paper.pt"  # the paper's architecture (see checkpoints/README)
KNOWN = {"ckpt", "guidance", "guidance_steps", "guidance_lr", "steps", "gif", "candidates", "centre_candidates",
         "proxy", "screen_iterations", "placer_params", "warm_cells", "cell_placer_warm"}


class MacroDiffMethod:
    name = "macrodiff"
    guidance = "cells"
    use_model = True
    needs_model = True
    uses_builtin_placer = True  # the cell-aware guidance runs the built-in placer's operators (hook API)
    default_ckpt = DEFAULT_CKPT
    candidates = 2  # samples drawn per seed, the best by the pipeline's proxy kept (see benchmarks/results)
    centre_candidates = 1  # of them, started at the core centre without the model (the hedge)
    proxy = "place"
    screen_iterations = 0  # > 0: successive halving (the candidates stop there, the best goes on)
    # the flow's cell placement goes on from the chosen candidate's own spread cells (its density weight), as
    # the second leg of a mixed-size run does, instead of placing them again from the core centre, when the
    # seed's cell placer takes a warm start (the flow's option cell_placer_warm: the built-in one); then the
    # candidates are ranked by the `warm` proxy (that placement, less detailed placement), else by `place`
    warm_cells = True
    guidance_defaults: dict = {}  # settings of this method's guidance (the user's options win)

    @property
    def input_files(self) -> list[Path]:
        """Files the flow hashes as inputs of the sample stage: a new default checkpoint reruns it."""
        return [self.default_ckpt] if self.use_model and self.default_ckpt.is_file() else []

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        from flow.placer.params import PlacerParams
        from macrodiff.sampler import MacroDiffPipeline, save_gif

        t0, c0 = time.perf_counter(), time.process_time()
        opts = dict(options or {})
        ckpt = Path(opts.get("ckpt") or self.default_ckpt) if self.use_model else None
        pipe = MacroDiffPipeline.from_pretrained(ckpt, device)
        mode = opts.get("guidance", self.guidance)
        settings = {**(self.guidance_defaults if mode == "cells" else {}), **guidance_overrides(mode, opts)}
        if mode == "cells":  # any cell-guidance key given as a method option (clusters=0, anchor=0.05, ...)
            settings.update({k: v for k, v in opts.items() if k in cell_guidance_keys()})
        pp = opts.get("placer_params")
        k = whole_option(opts, "candidates", self.candidates)
        warm = bool_option(opts, "warm_cells", self.warm_cells) and bool_option(opts, "cell_placer_warm", True) \
            and mode == "cells" and int(settings.get("clusters", -1)) < 0
        centre = whole_option(opts, "centre_candidates", min(self.centre_candidates, k - 1))  # one: the model's
        res = pipe.sample(design, seed=int(seed), guidance=mode, guidance_options=settings,
                          steps=whole_option(opts, "steps", 20), candidates=k, centre_candidates=centre,
                          proxy=opts.get("proxy") or ("warm" if warm else self.proxy),
                          screen_iterations=whole_option(opts, "screen_iterations", self.screen_iterations),
                          placer_params=PlacerParams.from_dict(dict(pp)) if pp else None,
                          record_path=bool(opts.get("gif")), warm_cells=warm)
        if res.cells is None:
            placed = macros_only(design, res.placement)
        else:  # the macros as sampled and the std cells where the chosen candidate spread them
            placed = macros_only(design, res.cells, (design.macro_mask | design.cell_mask) & design.movable)
        info = {"macros": int(res.graph["cell"].movable.sum()), **res.info,
                "ignored_options": sorted(set(opts) - KNOWN - cell_guidance_keys())}
        if opts.get("gif"):
            info["gif"] = str(save_gif(res.graph, res.output.path, Path(work_dir) / "macrodiff_path.gif"))
        if res.cells_weight is not None:
            info["warm_cells"] = {"density_weight": res.cells_weight,
                                  "from": f"candidate {res.info['chosen']}'s flat guidance, least-overflow iterate"}
        info["seconds"] = round(time.perf_counter() - t0, 3)
        info["cpu_seconds"] = round(time.process_time() - c0, 3)
        return MethodResult(placed, res.params, info)


def whole_option(opts: dict, key: str, default: int) -> int:
    """Method option ``key`` as a whole number (``default`` when absent); anything else is an error naming it."""
    v = opts.get(key, default)
    try:
        n = int(v)
    except (TypeError, ValueError):
        n = None
    if n is None or isinstance(v, bool) or (isinstance(v, float) and v != n):
        from macrodiff.errors import MacroDiffError

        raise MacroDiffError(f"method option {key}: expected a whole number, got {v!r}")
    return n


def bool_option(opts: dict, key: str, default: bool) -> bool:
    """Method option ``key`` as a yes/no (true/false, 1/0, yes/no; ``default`` when absent); anything else
    is an error naming it."""
    v = opts.get(key, default)
    if isinstance(v, bool):
        return v
    words = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}
    if str(v).strip().lower() in words:
        return words[str(v).strip().lower()]
    from macrodiff.errors import MacroDiffError

    raise MacroDiffError(f"method option {key}: expected true or false, got {v!r}")


def cell_guidance_keys() -> set[str]:
    from macrodiff.cellguide import CellGuidanceConfig

    return set(CellGuidanceConfig.__dataclass_fields__)


def guidance_overrides(mode: str, opts: dict) -> dict:
    """The guidance settings a user may override (``guidance_steps`` means placer iterations per DDIM
    step for ``cells``, Adam steps K otherwise); None where not given."""
    if mode == "cells":
        if opts.get("guidance_lr") is not None:
            from macrodiff.errors import MacroDiffError

            raise MacroDiffError("cells guidance has no learning rate (the placer's Nesterov picks its steps)")
        return {"iterations_per_step": opts.get("guidance_steps")}
    return {"steps": opts.get("guidance_steps"), "lr": opts.get("guidance_lr")}


class MacroDiffPaperMethod(MacroDiffMethod):
    name = "macrodiff-paper"
    guidance = "full"
    candidates = 1  # the paper's protocol: one sample a seed
    centre_candidates = 0
    proxy = "legal_macro_hpwl"
    uses_builtin_placer = False  # the paper's guidance is macro-level Adam, no placer
    warm_cells = False  # it places no cells
    default_ckpt = PAPER_CKPT


class GuidanceOnlyMethod(MacroDiffMethod):
    name = "guidance-only"
    use_model = False
    needs_model = False
    centre_candidates = 0  # every candidate starts at the centre anyway: no model
