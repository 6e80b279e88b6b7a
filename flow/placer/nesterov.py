"""Nesterov's accelerated gradient with Lipschitz step prediction and backtracking (ePlace)."""

from __future__ import annotations

import math
from collections.abc import Callable

import torch


class Nesterov:
    """Minimise with `grad_fn(v) -> preconditioned gradient`; `project(v)` keeps v feasible.

    Step alpha_k = |v_k - v_{k-1}| / |g_k - g_{k-1}| (inverse Lipschitz estimate); a step is
    redone with the new estimate while that estimate is below 0.95 alpha_k.
    """

    def __init__(self, v0: torch.Tensor, grad_fn: Callable[[torch.Tensor], torch.Tensor],
                 project: Callable[[torch.Tensor], torch.Tensor], init_step: float, max_backtracks: int = 10,
                 points: Callable | None = None):
        """`points(v, g, u, alpha, coef) -> (u_new, v_new)`: the step's two projected points in one call
        (flow.placer.ops.vector.nesterov_points, the threaded kernel on the CPU); by default `project` of
        v - alpha g and of u_new + coef (u_new - u), which is what it must compute."""
        self.grad_fn, self.project, self.max_bt = grad_fn, project, max_backtracks
        self.points = points or self._points
        self.u = project(v0.clone())
        self.v = self.u.clone()
        self.a = 1.0
        self.g = grad_fn(self.v)
        # initial Lipschitz estimate from a small step along the gradient
        gn = float(self.g.norm())
        probe = self.project(self.v - self.g * (init_step / max(gn, 1e-30)))
        gp = grad_fn(probe)
        self.alpha = self._lip(probe, self.v, gp, self.g, init_step / max(gn, 1e-30))
        self.evaluations = 2

    @staticmethod
    def _lip(v1, v0, g1, g0, fallback: float) -> float:
        dg = float((g1 - g0).norm())
        dv = float((v1 - v0).norm())
        return dv / dg if dg > 0 and dv > 0 else fallback

    def refresh(self) -> None:
        """Recompute the gradient at v after the objective changed (density weight, gamma)."""
        self.g = self.grad_fn(self.v)
        self.evaluations += 1

    def restart(self) -> None:
        """Drop the momentum (a = 1, the look-ahead point back on the iterate): the next step is a plain
        gradient step, the momentum builds up again from there."""
        self.a = 1.0
        if not torch.equal(self.v, self.u):
            self.v = self.u.clone()
            self.refresh()

    def _points(self, v, g, u, alpha: float, coef: float):
        u_new = self.project(v - alpha * g)
        return u_new, self.project(u_new + coef * (u_new - u))

    def step(self) -> None:
        alpha = self.alpha
        a_new = 0.5 * (1.0 + math.sqrt(4.0 * self.a * self.a + 1.0))
        coef = (self.a - 1.0) / a_new
        for _ in range(max(1, self.max_bt)):
            u_new, v_new = self.points(self.v, self.g, self.u, alpha, coef)
            g_new = self.grad_fn(v_new)
            self.evaluations += 1
            alpha_new = self._lip(v_new, self.v, g_new, self.g, alpha)
            if alpha_new > 0.95 * alpha:
                break
            alpha = alpha_new
        self.u, self.v, self.g, self.a, self.alpha = u_new, v_new, g_new, a_new, alpha_new
