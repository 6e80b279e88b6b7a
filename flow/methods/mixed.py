"""Mixed-size placement as a method: DREAMPlace's own mixed-size run when it is installed (and the placer
choice allows it), the built-in placer with `mixed=True` otherwise.

- `dreamplace-mixed` (the paper's DREAMPlace column): the mixed-size placement ITSELF is the result, macros
  and cells placed together by one run, legalized and detail-placed by the same placer. The method
  `places_cells`: the flow's legalize and place stages pass it through; finalize checks it (and repairs a
  cell-level illegality, marked in metrics.json), evaluate scores it.
- `mixed-macros`: only the macros of that run are kept; the flow legalizes them and places the cells
  around them again, as for every other macro method.
"""

from __future__ import annotations

from pathlib import Path

from flow.design import Design, Placement
from flow.methods.base import MethodResult, macros_only


def _run_mixed(design: Design, seed: int, device: str, work_dir: Path, options: dict
               ) -> tuple[Placement, dict, dict]:
    """One mixed-size run with the placer the options name: (placement, params, info)."""
    from flow.stages.placers import place_mixed, resolve_placer

    placer, why = resolve_placer(options.get("placer", "auto"))
    placement, params, info = place_mixed(
        design, design.placement, placer=placer, seed=seed, device=device, work_dir=Path(work_dir),
        placer_params=options.get("placer_params") or {}, timeout=float(options.get("timeout", 3600)),
    )
    return placement, {"placer": placer, **params}, {"placer": placer, "placer_reason": why, **info}


class MixedMethod:
    """The mixed-size placement itself: macros and cells from one run."""

    name = "dreamplace-mixed"
    uses_placer = True
    places_cells = True

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        placement, params, info = _run_mixed(design, seed, device, work_dir, options)
        info["final_placement"] = "one mixed-size run: macros and cells placed, legalized and detail-placed together"
        return MethodResult(placement, params, info)


class MixedMacrosMethod:
    """The macros of a mixed-size run; the flow places the cells around them again."""

    name = "mixed-macros"
    uses_placer = True

    def sample(self, design: Design, *, seed: int, device: str, work_dir: Path, options: dict) -> MethodResult:
        placement, params, info = _run_mixed(design, seed, device, work_dir, options)
        if "dreamplace_illegal" in info:  # its cells are discarded; its macros go to the flow's legalizer
            info["warnings"] = [f"DREAMPlace reported its mixed-size result illegal ({info['dreamplace_illegal'][0]});"
                                " only its macros are kept: the flow legalizes them and places the cells again"]
        return MethodResult(macros_only(design, placement), params, info)
