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
    from flow.dreamplace import find_dreamplace

    return find_dreamplace()


def _builtin(design: Design, placement: Placement, *, mixed: bool, seed: int, device: str, work_dir: Path,
             placer_params: dict, timeout: float, warm_weight: float | None = None) -> tuple[Placement, dict, dict]:
    from flow.placer import PlacerParams, place
    from flow.placer.threads import current_threads

    params = PlacerParams.from_dict(dict(placer_params)) if placer_params else PlacerParams()
    work_dir.mkdir(parents=True, exist_ok=True)
    res = place(design, placement, mixed=mixed, seed=seed, device=device, params=params,
                log_path=work_dir / ("placer-mixed.log" if mixed else "placer.log"), warm_weight=warm_weight)
    info = {"placer_hpwl": float(res.hpwl), "placer_legal": bool(res.legal), "placer_times": dict(res.times),
            "iterations": int(res.iterations), "gp_overflow": float(res.gp_overflow),
            "gp_overflow_limit": gp_limit(params.stop_overflow, params.gp_fail_overflow),
            "threads": current_threads()}
    return res.placement, dict(res.params), info


def _dreamplace(design: Design, placement: Placement, *, mixed: bool, seed: int, device: str, work_dir: Path,
                placer_params: dict, timeout: float) -> tuple[Placement, dict, dict]:
    # no warm start (`takes_warm_start`): from a sample's spread cells (`random_center_init_flag` 0, its own
    # density-weight rule) DREAMPlace ended 3.2 % above its own start on ibm01 (2.267e6 against 2.197e6,
    # runs/s36/dp_warm.py, 2026-12-24)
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
            "dreamplace_seconds": float(res.seconds), "dreamplace_version": str(res.version),
            "threads": int(res.params.get("num_threads", 1))}
    if res.report.overflow is not None:  # the last global-placement iteration line of its log
        from flow.placer.params import PlacerParams

        info["gp_overflow"] = float(res.report.overflow)
        info["gp_overflow_limit"] = gp_limit(float(res.params.get("stop_overflow", 0.1)),
                                             PlacerParams().gp_fail_overflow)
    warnings = []
    if res.report.rolled_back:
        info["dreamplace_rolled_back"] = list(res.report.rolled_back)
        warnings.append(f"DREAMPlace stopped its global placement early at its divergence check and rolled back "
                        f"to its best iterate (log: {res.log_path}), as its own flow does; not a failure")
    if res.illegal:
        info["dreamplace_illegal"] = list(res.illegal)
        warnings.append(f"DREAMPlace reported its mixed-size result illegal ({res.illegal[0]}; log: "
                        f"{res.log_path}); the finalize stage checks it and repairs what it can")
    if warnings:
        info["warnings"] = warnings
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


def gp_limit(stop_overflow: float, fail_overflow: float) -> float:
    """The overflow above which a cell placement's global placement has not converged."""
    return max(fail_overflow, 2.0 * stop_overflow)


RETRY_SEED = 7919  # the retry of an unconverged global placement starts from seed + this
# ... and DREAMPlace's retry stops at its own default stop overflow (dreamplace/params.json: 0.1) where the
# flow's ISPD2005 setting asks 0.07: on macros that leave it an overflow floor near 0.1 its density weight
# otherwise grows until the wirelength blows up (ibm02, runs/dp5 macrodiff seed 0: both tries at 0.07 failed,
# 5.216e6 after a roll-back; the retry at 0.1 converged, 4.474e6)
RETRY_STOP_OVERFLOW = {"dreamplace": 0.1}


def retry_params(placer: str, placer_params: dict) -> dict:
    """The placer parameters of the retry: the same, with DREAMPlace's stop overflow raised to its own
    default unless they ask a higher one."""
    params = dict(placer_params or {})
    floor = RETRY_STOP_OVERFLOW.get(placer)
    if floor is not None and float(params.get("stop_overflow", 0.0)) < floor:
        params["stop_overflow"] = floor
    return params


def place_cells(design: Design, placement: Placement, *, placer: str, warm_weight: float | None = None,
                **kw) -> tuple[Placement, dict, dict]:
    """Std cells placed around the macros and pads of `placement` (those stay put). With `warm_weight`
    their global placement starts where `placement` has them at that density weight, for a placer that
    takes a warm start (the built-in one; DREAMPlace does not: `_dreamplace`). A global placement that
    ends far above its stop overflow (the placer gave up: cells never spread) is retried once from another
    start (seed + RETRY_SEED, the cells from the core centre; DREAMPlace at its own default stop overflow,
    `retry_params`), with a warning; a second such run fails the seed with the reason."""
    warm = {} if warm_weight is None or not takes_warm_start(placer) else {"warm_weight": float(warm_weight)}
    pl, params, info = _call(placer, design, placement, False, **kw, **warm)
    info = {**info, "cells_start": "sample" if warm else "placer's own"}
    first = unconverged(placer, info)
    if first is None:
        return pl, params, {**info, "gp_converged": "gp_overflow" in info or None}
    import logging

    asked = kw.get("placer_params") or {}
    again = retry_params(placer, asked)
    changed = {k: v for k, v in again.items() if asked.get(k) != v}
    how = f"from seed {kw['seed'] + RETRY_SEED}" + (f" with {changed}" if changed else "")
    logging.getLogger("flow.stages").warning("%s: %s; retrying once %s", design.name, first, how)
    work = Path(kw["work_dir"])
    pl, params, info = _call(placer, design, placement, False, **{**kw, "seed": kw["seed"] + RETRY_SEED,
                                                                   "placer_params": again,
                                                                   "work_dir": work.with_name(work.name + "-retry")})
    second = unconverged(placer, info)
    if second is not None:
        from flow.errors import PlacementError

        raise PlacementError(f"{first}; the retry {how} too: {second}")
    warn = f"{first}; retried {how}, which converged (overflow {info['gp_overflow']:.3g})"
    return pl, params, {**info, "gp_converged": True, "gp_retried": first, "cells_start": "placer's own",
                        "warnings": [*info.get("warnings", []), warn]}


def takes_warm_start(placer: str) -> bool:
    """Whether placer callable `placer` takes a ``warm_weight`` (a registered one may not: its own start)."""
    import inspect

    fn = PLACERS.get(placer)
    return fn is not None and "warm_weight" in inspect.signature(fn).parameters


def unconverged(placer: str, info: dict) -> str | None:
    """Why a cell placement's global placement did not converge, or None."""
    ov, limit = info.get("gp_overflow"), info.get("gp_overflow_limit")
    if ov is None or limit is None or ov <= limit:
        return None
    return (f"{placer} global placement ended at overflow {ov:.3g}, far above its stop overflow (limit "
            f"{limit:.3g}): its cells were never spread")


def place_mixed(design: Design, placement: Placement, *, placer: str, **kw) -> tuple[Placement, dict, dict]:
    """Macros and cells placed together (pads stay put)."""
    return _call(placer, design, placement, True, **kw)
