"""Physics guidance on the predicted clean placement x0-hat (paper Sec. 3.3, Appendix C).

Adam for K steps at rate eta on L = w_hpwl * HPWL_WA + w_overlap * overlap area (normalized units).
Phase 1: w_hpwl 0.01, w_overlap 10, until HPWL stops improving (after a 50-step burn-in, the relative
HPWL improvement over the last ``window`` steps, in percent, falls below the threshold TH); phase 2:
w_hpwl 0.001, w_overlap 10. Gradient-norm clip 1; macros clamped into the core after every step.
Per-design K, eta, TH from ``data/paper_guidance_hyperparameters.csv``; defaults otherwise.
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

GUIDANCE_MODES = ("full", "overlap", "none")
HYPER_CSV = Path(__file__).parent / "data" / "paper_guidance_hyperparameters.csv"


@dataclass
class GuidanceConfig(StrictConfig):
    what = "guidance config key"  # class attributes (no annotation): not fields
    error_type = MacroDiffError

    mode: str = "full"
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
    """The guidance config of a design: the paper's K/eta/TH where listed, then explicit overrides."""
    cfg = GuidanceConfig(mode=mode)
    cfg = replace(cfg, **paper_hyperparameters().get(design, {}))
    return replace(cfg, **{k: v for k, v in overrides.items() if v is not None})


class PhysicsGuidance:
    """Callable refining x0-hat of the movable macros of one graph."""

    def __init__(self, config: GuidanceConfig | None = None):
        self.config = config or GuidanceConfig()

    def losses(self, data: HeteroData, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        pos = cell_positions(data, x)
        return net_hpwl_wa(data, pos, self.config.gamma).sum(), overlap_area(data, pos)

    def __call__(self, data: HeteroData, x0: torch.Tensor) -> tuple[torch.Tensor, dict]:
        cfg = self.config
        info = {"steps": 0, "switch_step": None}
        if cfg.mode == "none" or cfg.steps == 0:
            return x0, info
        with torch.enable_grad():
            x = clamp_to_core(data, x0.detach().clone()).requires_grad_(True)
            opt = torch.optim.Adam([x], lr=cfg.lr)
            phase2 = cfg.mode == "overlap"
            history: list[float] = []
            for k in range(cfg.steps):
                l_h, l_o = self.losses(data, x)
                w_h = 0.0 if cfg.mode == "overlap" else (cfg.w_hpwl_phase2 if phase2 else cfg.w_hpwl_phase1)
                loss = w_h * l_h + cfg.w_overlap * l_o
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_([x], cfg.clip)
                opt.step()
                with torch.no_grad():
                    x.copy_(clamp_to_core(data, x))
                history.append(float(l_h.detach()))
                if not phase2 and k >= cfg.burn_in and len(history) > cfg.window:
                    old = history[-1 - cfg.window]
                    gain = 100.0 * (old - history[-1]) / max(abs(old), 1e-12)
                    if gain < cfg.threshold:
                        phase2 = True
                        info["switch_step"] = k
            info["steps"] = cfg.steps
        return x.detach(), info
