"""Cell placers behind one signature: DREAMPlace (subprocess adapter) or the built-in placer.

`PLACERS` maps a name to `(cells, mixed)` callables; `register_placer` adds one (an internal trivial
placer in tests, say). Every callable returns `(placement, effective_params, info)`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from flow.design import Design, Placement
from flow.errors import FlowError

PlaceFn = Callable[..., tuple[Placement, dict, dict]]


def dreamplace_root() -> Path | None:
    try:
        from flow.dreamplace import find_dreamplace
    except ImportError:
        return None
    return find_dreamplace()


def _builtin(design: Design, placement: Placement, *, mixed: bool, seed: int, device: str, work_dir: Path,
             placer_params: dict, timeout: float) -> tuple[Placement, dict, dict]:
    try:
        from flow.placer import PlacerParams, place
    except ImportError as exc:
        raise FlowError(f"the built-in placer is not available in this build ({exc})") from exc
    params = PlacerParams.from_dict(dict(placer_params)) if placer_params else PlacerParams()
    work_dir.mkdir(parents=True, exist_ok=True)
    res = place(design, placement, mixed=mixed, seed=seed, device=device, params=params,
                log_path=work_dir / ("placer-mixed.log" if mixed else "placer.log"))
    info = {"placer_hpwl": float(res.hpwl), "placer_legal": bool(res.legal), "placer_times": dict(res.times),
            "iterations": int(res.iterations)}
    return res.placement, dict(res.params), info


def _dreamplace(design: Design, placement: Placement, *, mixed: bool, seed: int, device: str, work_dir: Path,
                placer_params: dict, timeout: float) -> tuple[Placement, dict, dict]:
    from flow.dreamplace import run_dreamplace

    fixed = design.fixed if mixed else (design.fixed | design.macro_mask)
    # a mixed-size result DREAMPlace calls illegal comes back for the finalize stage to check and repair;
    # cells placed around fixed macros must be legal as DREAMPlace returns them
    res = run_dreamplace(design, placement, fixed=fixed, work_dir=work_dir, seed=seed, device=device,
                         timeout=timeout, overrides=dict(placer_params) or None, accept_illegal=mixed)
    out = res.placement.copy()
    keep = fixed  # whatever was fixed stays exactly where it was
    out.x[keep], out.y[keep], out.orient[keep] = placement.x[keep], placement.y[keep], placement.orient[keep]
    params = {"params_json": str(res.params_path), "overrides": dict(placer_params)}
    try:
        import json

        params = {**json.loads(Path(res.params_path).read_text()), **params}
    except (OSError, ValueError):
        pass
    info = {"dreamplace_whpwl": float(res.whpwl), "dreamplace_log": str(res.log_path),
            "dreamplace_seconds": float(res.seconds), "dreamplace_version": str(res.version)}
    if res.illegal:
        info["dreamplace_illegal"] = list(res.illegal)
        info["warnings"] = [f"DREAMPlace reported its mixed-size result illegal ({res.illegal[0]}; log: "
                            f"{res.log_path}); the finalize stage checks it and repairs what it can"]
    return out, params, info


PLACERS: dict[str, PlaceFn] = {"builtin": _builtin, "dreamplace": _dreamplace}


def register_placer(name: str, fn: PlaceFn) -> None:
    """Add a placer callable (same keyword signature as the built-in one)."""
    PLACERS[name] = fn


def resolve_placer(choice: str | None) -> tuple[str, str]:
    """(placer name, why): `auto` takes DREAMPlace when installed, the built-in placer otherwise."""
    choice = choice or "auto"
    if choice == "auto":
        root = dreamplace_root()
        if root is not None:
            return "dreamplace", f"auto: DREAMPlace found at {root}"
        return "builtin", "auto: DREAMPlace not installed (DREAMPLACE_ROOT, third_party/dreamplace/install): built-in"
    if choice == "dreamplace":
        root = dreamplace_root()
        if root is None:
            raise FlowError("--placer dreamplace: DREAMPlace is not installed "
                            "(set DREAMPLACE_ROOT to a folder holding dreamplace/Placer.py)")
        return "dreamplace", f"requested: DREAMPlace at {root}"
    if choice in PLACERS:
        return choice, "requested"
    raise FlowError(f"unknown placer {choice!r} (auto, {', '.join(PLACERS)})")


def _call(placer: str, design: Design, placement: Placement, mixed: bool, **kw) -> tuple[Placement, dict, dict]:
    if placer not in PLACERS:
        raise FlowError(f"unknown placer {placer!r}")
    pl, params, info = PLACERS[placer](design, placement, mixed=mixed, **kw)
    if not (np.isfinite(pl.x).all() and np.isfinite(pl.y).all()):
        from flow.errors import PlacementError

        raise PlacementError(f"placer {placer!r} returned non-finite positions")
    return pl, params, info


def place_cells(design: Design, placement: Placement, *, placer: str, **kw) -> tuple[Placement, dict, dict]:
    """Std cells placed around the macros and pads of `placement` (those stay put)."""
    return _call(placer, design, placement, False, **kw)


def place_mixed(design: Design, placement: Placement, *, placer: str, **kw) -> tuple[Placement, dict, dict]:
    """Macros and cells placed together (pads stay put)."""
    return _call(placer, design, placement, True, **kw)
