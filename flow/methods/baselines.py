"""Sanity baselines: `initial` (the design's .pl) and `random` (seeded uniform positions in the core)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flow.design import Design
from flow.methods.base import MethodResult


class InitialMethod:
    name = "initial"

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        from flow.generate.marker import oracle_note

        movable = design.macro_mask & design.movable
        info: dict = {"macros": int(movable.sum())}
        folder = Path(design.source["nodes"]).parent if "nodes" in design.source else None
        note = oracle_note(folder, design.name) if folder is not None else None
        if note:  # a `generate --like` design whose .pl is the answer its nets encode
            info.update(oracle=True, warnings=[note])
        return MethodResult(design.placement.copy(), {"source": "design .pl"}, info)


class RandomMethod:
    name = "random"

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        mask = design.macro_mask & design.movable
        p = design.placement.copy()
        w, h = design.oriented_size(p.orient)
        xl, yl, xh, yh = design.core
        rng = np.random.default_rng(seed)
        u = rng.random((2, int(mask.sum())))
        p.x[mask] = xl + u[0] * np.maximum(xh - xl - w[mask], 0.0)
        p.y[mask] = yl + u[1] * np.maximum(yh - yl - h[mask], 0.0)
        return MethodResult(p, {"seed": seed, "distribution": "uniform lower-left inside the core"},
                            {"macros": int(mask.sum())})
