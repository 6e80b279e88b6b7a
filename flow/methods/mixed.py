"""`dreamplace-mixed`: analytical mixed-size placement (the paper's DREAMPlace column).

DREAMPlace's own mixed-size run when it is installed (and the placer choice allows it), the built-in
placer with `mixed=True` otherwise; only the resulting macro positions are kept (the flow's later
stages legalize the macros and place the cells around them, as for every other method).
"""

from __future__ import annotations

from pathlib import Path

from flow.design import Design
from flow.methods.base import MethodResult, macros_only


class MixedMethod:
    name = "dreamplace-mixed"
    uses_placer = True

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        from flow.stages.placers import place_mixed, resolve_placer

        placer, why = resolve_placer(options.get("placer", "auto"))
        placement, params, info = place_mixed(
            design, design.placement, placer=placer, seed=seed, device=device, work_dir=Path(work_dir),
            placer_params=options.get("placer_params") or {}, timeout=float(options.get("timeout", 3600)),
        )
        info = {"placer": placer, "placer_reason": why, **info}
        return MethodResult(macros_only(design, placement), {"placer": placer, **params}, info)
