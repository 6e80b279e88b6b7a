"""Detailed placement alone, screened: from the same legal placements of ICCAD04 ibm01-04, 06 (seeds 0-2,
1 thread), each variant's HPWL and CPU seconds, one JSON line per design and seed.

    python benchmarks/dp_screen.py TAG [KEY=VALUE ...] [--mode mixed|fixed] [--cache DIR] >> screen.jsonl

The legal placements (the flow's mixed-size run, or the cells around DREAMPlace's stored macros with
``--mode fixed``, detailed placement off) are made once into ``--cache`` and read back by every variant.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from flow.bookshelf import read_placement, write_pl
from flow.bookshelf.locate import load_design
from flow.commands.place import _parse_params
from flow.errors import FlowError
from flow.metrics import hpwl
from flow.placer import PlacerParams, place
from flow.placer.bench import reference_dir
from flow.placer.detailed import detailed_place

DESIGNS = ("ibm01", "ibm02", "ibm03", "ibm04", "ibm06")


def legal_start(name: str, seed: int, mode: str, cache: Path):
    """(design, its legal placement before detailed placement), made once into `cache`."""
    d = load_design(name, None)
    if mode == "fixed":
        pl, m = d.placement.copy(), d.macro_mask
        g = read_placement(reference_dir() / f"{name}.macros.pl", d, require_all=False)
        pl.x[m], pl.y[m], pl.orient[m] = g.x[m], g.y[m], g.orient[m]
        pl.fixed_flag[m] = True
        d = d.with_placement(pl)
    f = cache / f"{name}_{seed}{'' if mode == 'mixed' else '_fixed'}.pl"
    if not f.exists():
        r = place(d, d.placement, mixed=mode == "mixed", seed=seed, params=PlacerParams(detailed=False), device="cpu")
        write_pl(f, d.with_placement(r.placement), r.placement)
    return d, read_placement(f, d)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tag")
    ap.add_argument("params", nargs="*", help="PlacerParams KEY=VALUE")
    ap.add_argument("--mode", choices=("mixed", "fixed"), default="mixed")
    ap.add_argument("--cache", type=Path, default=Path("runs/dp_screen"))
    a = ap.parse_args()
    try:
        params = PlacerParams.from_dict(_parse_params(tuple(a.params)))  # the KEY=VALUE of `flow place --param`
    except FlowError as exc:
        raise SystemExit(f"error: {exc}") from None
    a.cache.mkdir(parents=True, exist_ok=True)
    for seed in (0, 1, 2):
        for name in DESIGNS:
            d, p = legal_start(name, seed, a.mode, a.cache)
            cells = np.flatnonzero(d.cell_mask & d.movable)
            t = time.process_time()
            out, _ = detailed_place(d, p, cells, params, seed=seed)
            print(json.dumps({"tag": a.tag, "mode": a.mode, "design": name, "seed": seed, "hpwl": hpwl(d, out),
                              "lg": hpwl(d, p), "cpu": round(time.process_time() - t, 3)}), flush=True)


if __name__ == "__main__":
    main()
