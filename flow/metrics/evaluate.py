"""`evaluate()`: every exact metric of a placement in one dict (what `flow eval --json` prints)."""

from __future__ import annotations

import time

import numpy as np

from flow.design import Design, Placement
from flow.metrics.congestion import DEFAULT_TRACKS, congestion
from flow.metrics.density import default_bins, density_overflow
from flow.metrics.hpwl import macro_hpwl, net_hpwl
from flow.metrics.legality import check_legality


def evaluate(design: Design, placement: Placement | None = None, reference: Placement | None = None,
             bins: int | None = None, gcells: int | None = None, tracks: float = DEFAULT_TRACKS) -> dict:
    """HPWL (unweighted, `.wts`-weighted, macro-level), legality, displacement and density overflow.

    ``macro_hpwl`` is the macro-level HPWL that MaskPlace and WireMask-BBO report (nets restricted to
    macro and pad pins, >= 2 such pins); ``hpwl`` is the full-design HPWL (DREAMPlace, MacroDiff+ Table 1);
    ``congestion`` the RUDY routability figures (:mod:`flow.metrics.congestion`, ``gcells`` and ``tracks``).
    Bad input (wrong lengths, NaN / inf positions) raises PlacementError naming the node.
    """
    d = design
    p = d.placement if placement is None else placement
    t0 = time.perf_counter()
    rep = check_legality(d, p, reference)  # validates the placement first
    t1 = time.perf_counter()
    per_net = net_hpwl(d, p)
    out = {
        "design": d.name,
        "hpwl": float(per_net.sum()),
        "hpwl_weighted": float((per_net * d.net_weight).sum()),
        "macro_hpwl": macro_hpwl(d, p),
    }
    t2 = time.perf_counter()
    nb = int(bins) if bins else default_bins(d)
    out["density_overflow"] = density_overflow(d, p, nb)
    out["density_bins"] = nb
    t3 = time.perf_counter()
    out["congestion"] = congestion(d, p, bins=gcells, tracks=tracks)
    t4 = time.perf_counter()
    r = rep.to_dict()
    out.update(
        legal=rep.legal,
        violations=r["violations"],
        violation_areas={
            "outside_core": rep.outside_core_area,
            "cell_cell_overlap": rep.cell_cell_overlap_area,
            "cell_macro_overlap": rep.cell_macro_overlap_area,
            "macro_macro_overlap": rep.macro_macro_overlap_area,
        },
        macro_overlap_area=rep.macro_overlap_area,
        fixed_moved_max=rep.fixed_moved_max,
        fixed_fixed_overlaps=rep.fixed_fixed_overlaps,
        macros_off_grid=rep.macros_off_grid,
        overlap_truncated=rep.overlap_truncated,
        displacement_total=rep.displacement_total,
        displacement_max=rep.displacement_max,
        macro_displacement_total=rep.macro_displacement_total,
        macro_displacement_max=rep.macro_displacement_max,
        examples=rep.examples,
        num_nodes=int(d.num_nodes),
        num_nets=int(d.num_nets),
        num_pins=int(d.num_pins),
        num_macros=int(d.macro_mask.sum()),
        num_movable_macros=int((d.macro_mask & d.movable).sum()),
        num_cells=int(d.cell_mask.sum()),
        num_pads=int(d.pad_mask.sum()),
        seconds={"legality": t1 - t0, "hpwl": t2 - t1, "density": t3 - t2, "congestion": t4 - t3},
    )
    for k, v in out.items():
        if isinstance(v, np.generic):
            out[k] = v.item()
    return out
