"""DDPM noise schedule (training) and DDIM stepping (sampling), diffusers-style.

Linear betas 1e-4 .. 0.02 over 200 training steps; ``set_timesteps(20)`` picks 20 evenly spaced
steps; ``step`` returns ``(prev_sample, pred_original_sample)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from flow.config import StrictConfig
from macrodiff.errors import MacroDiffError


@dataclass
class SchedulerConfig(StrictConfig):
    what = "scheduler config key"  # class attributes (no annotation): not fields
    error_type = MacroDiffError

    num_train_timesteps: int = 200
    beta_start: float = 1e-4
    beta_end: float = 0.02
    clip_sample: bool = True
    clip_range: float = 1.0


class DDIMScheduler:
    """DDPM forward process + deterministic (eta = 0 by default) DDIM reverse steps."""

    def __init__(self, config: SchedulerConfig | None = None):
        self.config = config or SchedulerConfig()
        c = self.config
        if c.num_train_timesteps < 2 or not (0 < c.beta_start < c.beta_end < 1):
            raise MacroDiffError(f"bad scheduler config {c}")
        self.betas = torch.linspace(c.beta_start, c.beta_end, c.num_train_timesteps, dtype=torch.float64)
        self.alphas_cumprod = torch.cumprod(1.0 - self.betas, 0)
        self.timesteps = torch.arange(c.num_train_timesteps - 1, -1, -1)
        self.num_inference_steps = c.num_train_timesteps

    @classmethod
    def from_config(cls, d: dict) -> DDIMScheduler:
        return cls(SchedulerConfig.from_dict(d))

    # ----- training ----------------------------------------------------------------------------
    def _abar(self, t: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        a = self.alphas_cumprod.to(like.device)[t.to(like.device)].to(like.dtype)
        return a.view(-1, *([1] * (like.dim() - 1))) if a.dim() else a

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise; ``t`` is one step per row of x0 (or a scalar)."""
        a = self._abar(t, x0)
        return a.sqrt() * x0 + (1 - a).sqrt() * noise

    # ----- sampling ----------------------------------------------------------------------------
    def set_timesteps(self, num_inference_steps: int = 20) -> None:
        n = self.config.num_train_timesteps
        if not 1 <= num_inference_steps <= n:
            raise MacroDiffError(f"num_inference_steps must be in 1..{n}, got {num_inference_steps}")
        ratio = n // num_inference_steps
        self.num_inference_steps = num_inference_steps
        self.timesteps = (torch.arange(num_inference_steps - 1, -1, -1) * ratio).long()

    def prev_timestep(self, t: int) -> int:
        return int(t) - self.config.num_train_timesteps // self.num_inference_steps

    def pred_original(self, x_t: torch.Tensor, eps: torch.Tensor, t: int) -> torch.Tensor:
        a = self.alphas_cumprod[int(t)].item()
        return (x_t - (1 - a) ** 0.5 * eps) / a**0.5

    def eps_from_x0(self, x_t: torch.Tensor, x0: torch.Tensor, t: int) -> torch.Tensor:
        a = self.alphas_cumprod[int(t)].item()
        return (x_t - a**0.5 * x0) / (1 - a) ** 0.5

    def step(self, eps: torch.Tensor, t: int, x_t: torch.Tensor, *, eta: float = 0.0,
             generator: torch.Generator | None = None, x0: torch.Tensor | None = None
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """One DDIM step t -> prev; ``x0`` overrides the predicted clean sample (guided x0)."""
        a_t = self.alphas_cumprod[int(t)].item()
        tp = self.prev_timestep(t)
        a_p = self.alphas_cumprod[tp].item() if tp >= 0 else 1.0
        if x0 is None:
            x0 = self.pred_original(x_t, eps, t)
            if self.config.clip_sample:
                r = self.config.clip_range
                x0 = x0.clamp(-r, r)
        eps = self.eps_from_x0(x_t, x0, t)
        var = (1 - a_p) / (1 - a_t) * (1 - a_t / a_p)
        sigma = eta * max(var, 0.0) ** 0.5
        prev = a_p**0.5 * x0 + max(1 - a_p - sigma**2, 0.0) ** 0.5 * eps
        if sigma > 0:
            z = torch.randn(x_t.shape, generator=generator, dtype=x_t.dtype, device="cpu").to(x_t.device)
            prev = prev + sigma * z
        return prev, x0
