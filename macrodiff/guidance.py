"""Physics guidance on the predicted clean placement x0-hat (paper Sec. 3.3, Appendix C), and beyond.

Modes (``GUIDANCE_MODES``):
- ``full`` (the paper): Adam for K steps at rate eta on L = w_hpwl * HPWL_WA + w_overlap * overlap
  area (normalized units). Phase 1: w_hpwl 0.01, w_overlap 10, until HPWL stops improving (after a
  50-step burn-in, the relative HPWL improvement over the last ``window`` steps, in percent, falls
  below the threshold TH); phase 2: w_hpwl 0.001, w_overlap 10. Gradient-norm clip 1; macros clamped
  into the core after every step. Per-design K, eta, TH from ``data/paper_guidance_hyperparameters.csv``.
- ``overlap``: the paper's loss without HPWL (ablation); ``none``: no guidance (ablation).
- ``macro`` (scale-free macro-level): L = HPWL_WA / HPWL_WA(start of the sampling run) + lambda *
  overlap / total macro area, lambda rising geometrically from ``lam_start`` to ``lam_end`` and the
  rate decaying geometrically from eta to ``lr_end_factor`` x eta over the whole sampling run, so K
  and eta transfer between designs and the overlap weight does not dominate from step 0.
- ``cells`` (cell-aware, the default): std cells as clusters in one mixed-size global placement
  with the macros (:mod:`macrodiff.cellguide`); built per design by :func:`make_guidance`.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from pathlib import Path

import torch
from torch_geometric.data import HeteroData

from flow.config import StrictConfig
from macrodiff.errors import MacroDiffError
from macrodiff.physics import DEFAULT_GAMMA, cell_positions, clamp_to_core, net_hpwl_wa, overlap_area

GUIDANCE_MODES = ("cells", "macro", "full", "overlap", "none")
DEFAULT_MODE = "cells"
HYPER_CSV = Path(__file__).parent / "data" / "paper_guidance_hyperparameters.csv"


@dataclass
class GuidanceConfig(StrictConfig):
    what = "guidance config key"  # class attributes (no annotation): not fields
    error_type = MacroDiffError

    mode: str = "full"  # the paper's; the product default is DEFAULT_MODE (make_guidance)
    steps: int = 100  # K for designs not in the paper's table (300 cost 3x the time on ibm01, no better)
    lr: float = 0.01  # eta
    threshold: float = 0.1  # TH, percent HPWL improvement per window
    burn_in: int = 50
    window: int = 10
    w_hpwl_phase1: float = 0.01
    w_hpwl_phase2: float = 0.001
    w_overlap: float = 10.0
    clip: float = 1.0
    gamma: float = DEFAULT_GAMMA
    lam_start: float = 1e-2  # macro mode: overlap weight at the start / end of the sampling run
    lam_end: float = 1e2
    lr_end_factor: float = 0.1

    def __post_init__(self) -> None:
        if self.mode not in GUIDANCE_MODES:
            raise MacroDiffError(f"guidance must be one of {GUIDANCE_MODES}, got {self.mode!r}")
        if self.steps < 0 or self.lr <= 0:
            raise MacroDiffError(f"guidance steps must be >= 0 and lr > 0 (got {self.steps}, {self.lr})")



def paper_hyperparameters(path: Path = HYPER_CSV) -> dict[str, dict]:
    """design -> {steps, lr, threshold} from the paper's Appendix C table."""
    out: dict[str, dict] = {}
    with open(path, newline="") as f:
        for line, row in enumerate(csv.DictReader(f), start=2):
            try:
                out[row["design"]] = {"steps": int(row["max_guidance_steps"]), "lr": float(row["learning_rate"]),
                                      "threshold": float(row["hpwl_plateau_threshold"])}
            except (KeyError, ValueError, TypeError) as exc:
                raise MacroDiffError(f"{path}:{line}: bad guidance row: {exc}") from None
    return out


def config_for(design: str, mode: str = "full", **overrides) -> GuidanceConfig:
    """The guidance config of a design: the paper's K/eta/TH where listed (paper modes), then overrides."""
    cfg = GuidanceConfig(mode=mode)
    if mode in ("full", "overlap"):  # the paper's per-design table belongs to the paper's loss
        cfg = replace(cfg, **paper_hyperparameters().get(design, {}))
    return replace(cfg, **{k: v for k, v in overrides.items() if v is not None})


class PhysicsGuidance:
    """Callable refining x0-hat of the movable macros of one graph."""

    def __init__(self, config: GuidanceConfig | None = None):
        self.config = config or GuidanceConfig()
        self._h0: float | None = None  # macro mode: HPWL at the start of the run

    def losses(self, data: HeteroData, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        pos = cell_positions(data, x)
        return net_hpwl_wa(data, pos, self.config.gamma).sum(), overlap_area(data, pos)

    def __call__(self, data: HeteroData, x0: torch.Tensor, step: int = 0, num_steps: int = 1
                 ) -> tuple[torch.Tensor, dict]:
        """Refine ``x0`` at DDIM step ``step`` of ``num_steps`` (the macro mode's schedules span the run)."""
        cfg = self.config
        info = {"steps": 0, "switch_step": None}
        if cfg.mode == "none" or cfg.steps == 0:
            return x0, info
        with torch.enable_grad():
            x = clamp_to_core(data, x0.detach().clone()).requires_grad_(True)
            if cfg.mode == "macro":
                self._macro_steps(data, x, step, num_steps)
            else:
                info["switch_step"] = self._paper_steps(data, x)
            info["steps"] = cfg.steps
        return x.detach(), info

    def _paper_steps(self, data: HeteroData, x: torch.Tensor) -> int | None:
        """The paper's two-phase Adam loop (``full``) or its overlap-only ablation; returns the switch step."""
        cfg = self.config
        opt = torch.optim.Adam([x], lr=cfg.lr)
        phase2 = cfg.mode == "overlap"
        switch = None
        history: list[float] = []
        for k in range(cfg.steps):
            l_h, l_o = self.losses(data, x)
            w_h = 0.0 if cfg.mode == "overlap" else (cfg.w_hpwl_phase2 if phase2 else cfg.w_hpwl_phase1)
            self._adam_step(opt, data, x, w_h * l_h + cfg.w_overlap * l_o)
            history.append(float(l_h.detach()))
            if not phase2 and k >= cfg.burn_in and len(history) > cfg.window:
                old = history[-1 - cfg.window]
                gain = 100.0 * (old - history[-1]) / max(abs(old), 1e-12)
                if gain < cfg.threshold:
                    phase2 = True
                    switch = k
        return switch

    def _macro_steps(self, data: HeteroData, x: torch.Tensor, step: int, num_steps: int) -> None:
        """Scale-free HPWL + rising overlap weight, schedules over the whole run (``num_steps`` calls)."""
        cfg = self.config
        c = data["cell"]
        if step == 0 or self._h0 is None:
            self._h0 = max(float(self.losses(data, x)[0].detach()), 1e-9)
        area = float((c.size[c.movable].prod(1)).sum().clamp_min(1e-9))
        total = max(cfg.steps * num_steps, 1)
        opt = torch.optim.Adam([x], lr=cfg.lr)
        for k in range(cfg.steps):
            u = (step * cfg.steps + k) / total
            lam = cfg.lam_start * (cfg.lam_end / cfg.lam_start) ** u
            for group in opt.param_groups:
                group["lr"] = cfg.lr * cfg.lr_end_factor**u
            l_h, l_o = self.losses(data, x)
            self._adam_step(opt, data, x, l_h / self._h0 + lam * l_o / area)

    def _adam_step(self, opt: torch.optim.Optimizer, data: HeteroData, x: torch.Tensor, loss: torch.Tensor) -> None:
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_([x], self.config.clip)
        opt.step()
        with torch.no_grad():
            x.copy_(clamp_to_core(data, x))


def make_guidance(design, data: HeteroData, mode: str = DEFAULT_MODE, *, seed: int = 0, device: str = "cpu",
                  placer_params=None, **overrides):
    """The guidance of one design: :class:`CellGuidance` for ``cells`` (on the user's ``placer_params``,
    a PlacerParams), else :class:`PhysicsGuidance` with :func:`config_for`'s settings (``overrides`` of
    None are ignored)."""
    if mode == "cells":
        from macrodiff.cellguide import CellGuidance, CellGuidanceConfig

        keys = {k: v for k, v in overrides.items() if v is not None and k in CellGuidanceConfig.__dataclass_fields__}
        unknown = {k for k, v in overrides.items() if v is not None} - set(keys)
        if unknown:
            raise MacroDiffError(f"cells guidance does not take {sorted(unknown)}")
        return CellGuidance(design, data, config=CellGuidanceConfig(**keys), seed=seed, device=device,
                            placer_params=placer_params)
    return PhysicsGuidance(config_for(design.name, mode, **overrides))
