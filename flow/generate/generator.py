"""Generated mixed-size designs with a hidden legal reference placement.

`generate_design` builds the geometry first (rows, macros without overlap, std cells packed into
rows around them, pads just outside the core), then nets from spatial neighbourhoods of that
reference placement, so the reference HPWL is a known, good upper bound on the optimum. The
design's own placement keeps fixed objects where the reference has them and puts every movable
object at the core centre (not legal), so a placer cannot start from the answer.

`like=AUX` keeps a real design's nodes, sizes, rows, terminals and fixed positions and generates
only the reference placement of its movable objects and its nets.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from flow.design import DIR_CODE, Design, Placement, Rows
from flow.errors import FlowError, PlacementError
from flow.generate.geometry import make_rows, pack_cells, place_macros, ring_pads
from flow.generate.nets import build_nets, pin_sites

ROW_HEIGHT = 12.0
NETS_PER_NODE = 1.05  # ISPD2005: adaptec1 1.046, bigblue4 1.024
PINS_PER_NET = 4.0  # ISPD2005: adaptec1 4.27, bigblue4 3.99
# net / pin counts of real designs whose shared copies lack the .nets (../shared/benchmarks/README.md)
MACRO_AREA_CAP = 0.35
KNOWN_COUNTS = {"adaptec1": (221_142, 944_053)}


def _names(prefix: str, n: int, start: int = 0) -> np.ndarray:
    return np.strings.add(prefix, np.arange(start, start + n).astype(str)).astype(object)


def _synthetic_nodes(rng: np.random.Generator, cells: int, macros: int, pads: int, utilization: float):
    """Sizes, rows and the reference placement of a synthetic design."""
    if cells < 0 or macros < 0 or pads < 0:
        raise FlowError("cells, macros and pads must be >= 0")
    if cells + macros + pads == 0:
        raise FlowError("nothing to generate: cells, macros and pads are all 0")
    if not 0.05 <= utilization <= 0.95:
        raise FlowError(f"utilization must lie in [0.05, 0.95], got {utilization}")
    rh = ROW_HEIGHT
    cw = np.minimum(2 + rng.geometric(0.35, size=cells) - 1, 16).astype(np.float64)  # sites, mean ~4.9
    cell_area = float(cw.sum()) * rh
    side0 = np.sqrt(max(cell_area, 100 * rh * rh) / utilization)
    # macro sides 3-12% of the core side; many macros shrink so they cover at most ~35% of the core
    scale = min(1.0, float(np.sqrt(MACRO_AREA_CAP / (max(macros, 1) * 0.0063))))
    mw = np.maximum(np.round(rng.uniform(0.03, 0.12, macros) * side0 * scale), 2 * rh)
    mh = np.round(rng.uniform(0.03, 0.12, macros) * side0 * scale)
    mh = np.maximum(mh, rh + 1 + rng.integers(0, int(rh), macros))
    core_area = (cell_area + float((mw * mh).sum())) / utilization
    for attempt in range(12):  # a crowded core (few cells, big macros) grows until everything fits
        num_rows = max(int(np.ceil(np.sqrt(core_area) / rh)), 2)
        num_sites = max(int(np.ceil(core_area / (num_rows * rh))), 4)
        rows = make_rows(num_rows, num_sites, rh, x0=rh, y0=rh)
        core = (rh, rh, rh + num_sites, rh + num_rows * rh)
        limit_w, limit_h = 0.5 * num_sites, max(0.5 * num_rows * rh, rh + 1)
        mw, mh = np.minimum(mw, np.floor(limit_w)), np.minimum(mh, np.floor(limit_h))
        try:
            mx, my = place_macros(rng, mw, mh, core, rh)
            boxes = np.column_stack([mx, my, mx + mw, my + mh])
            cx, cy = pack_cells(rows, cw.astype(np.int64), boxes, rng)
            break
        except PlacementError:
            if attempt == 11:
                raise
            core_area *= 1.15
    px, py = ring_pads(rng, pads, core, size=1.0)
    n = cells + macros + pads
    width = np.concatenate([cw, mw, np.ones(pads)])
    height = np.concatenate([np.full(cells, rh), mh, np.ones(pads)])
    terminal = np.zeros(n, dtype=bool)
    terminal[cells + macros :] = True
    names = np.concatenate([_names("c", cells), _names("m", macros), _names("p", pads)])
    ref_x = np.concatenate([cx, mx, px])
    ref_y = np.concatenate([cy, my, py])
    return names, width, height, terminal, np.zeros(n, dtype=bool), rows, ref_x, ref_y


def _like_nodes(rng: np.random.Generator, like: Path, shuffle: bool = False):
    """A real design's nodes, rows and fixed positions; movable macros and cells placed legally.

    Returns (design, x, y, shuffled): with `shuffle`, the fixed macros inside the core (an original
    ISPD2005 design's macros) get new legal reference positions too (`shuffled` marks them), so the nets
    drawn around the reference do not encode the positions the design's `.pl` keeps for them.
    """
    from flow.bookshelf import read_design

    src = read_design(like, allow_missing=True)
    if "pl" not in src.source and src.terminal.any():
        raise FlowError(f"{like}: --like needs the design's .pl for the positions of its fixed objects")
    rh = src.rows.row_height
    fixed = src.fixed
    p = src.placement
    x, y = p.x.copy(), p.y.copy()
    core = src.core
    kind = src.kind
    ow, oh = src.oriented_size()  # fixed objects keep their orientation; movable ones are placed as N
    ow, oh = np.where(fixed, ow, src.width), np.where(fixed, oh, src.height)
    shuffled = fixed & (kind == 1) & shuffle
    block = fixed & (kind != 2) & ~src.terminal_ni & (src.width * src.height > 0) & ~shuffled
    boxes = np.column_stack([x, y, x + ow, y + oh])[block]
    tall = (~fixed & (src.height > rh + 1e-9)) | shuffled
    if tall.any():
        try:
            mx, my = place_macros(rng, ow[tall], oh[tall], core, rh, obstacles=boxes)
        except PlacementError as exc:
            raise FlowError(f"{like}: no legal new position for every macro ({exc}); try another --seed") from None
        x[tall], y[tall] = mx, my
        boxes = np.concatenate([boxes, np.column_stack([mx, my, mx + ow[tall], my + oh[tall]])])
    cell = ~fixed & ~tall
    sp = float(src.rows.site_spacing.max())
    sites = np.ceil(src.width[cell] / sp - 1e-9).astype(np.int64)
    cx, cy = pack_cells(src.rows, sites, boxes, rng)
    x[cell], y[cell] = cx, cy
    return src, x, y, shuffled


def generate_design(
    cells: int = 2000,
    macros: int = 10,
    pads: int = 40,
    utilization: float = 0.7,
    seed: int = 0,
    like: Path | str | None = None,
    nets: int | None = None,
    pins: int | None = None,
    name: str | None = "gen",
    max_degree: int | None = None,
    shuffle_macros: bool = False,
) -> tuple[Design, Placement]:
    """A generated design and its hidden legal reference placement (deterministic for a seed).

    Synthetic: `cells` std cells (one row high, 2-16 sites), `macros` movable macros, `pads` fixed
    1x1 pads outside the core, rows sized for `utilization`. With `like`, the real design's nodes,
    rows and fixed objects are kept (cells/macros/pads/utilization ignored). `nets` / `pins` default
    to the real design's counts (like) or ~1.05 nets per node and 4 pins per net.

    With `like`, the nets are drawn around the fixed macros' real positions, so on an original-format
    ISPD2005 design the `.pl` is the answer the nets encode (`initial_is_oracle` in generator_params);
    `shuffle_macros` draws them around new legal positions of those macros (the `.pl` keeps the real ones).
    """
    if shuffle_macros and like is None:
        raise FlowError("--shuffle-macros needs --like (a synthetic design's macros start at the core centre)")
    rng = np.random.default_rng(seed)
    src, shuffled = None, None
    if like is not None:
        src, ref_x, ref_y, shuffled = _like_nodes(rng, Path(like), shuffle_macros)
        names, width, height = src.node_names, src.width, src.height
        terminal, terminal_ni, rows = src.terminal, src.terminal_ni, src.rows
        fixed_flag = src.placement.fixed_flag | terminal
        orient = src.placement.orient.copy()
        orient[~fixed_flag] = 0
        if name in (None, "gen"):
            name = f"{Path(like).stem}_like"
        if nets is None and src.num_nets:
            nets = src.num_nets
        if pins is None and src.num_pins:
            pins = src.num_pins
        known = KNOWN_COUNTS.get(Path(like).stem)
        if known and nets is None and pins is None:
            nets, pins = known
    else:
        names, width, height, terminal, terminal_ni, rows, ref_x, ref_y = _synthetic_nodes(
            rng, int(cells), int(macros), int(pads), float(utilization)
        )
        fixed_flag = terminal.copy()
        orient = np.zeros(len(names), dtype=np.int8)
    n = len(names)
    nets = int(round(NETS_PER_NODE * n)) if nets is None else int(nets)
    pins = int(round(PINS_PER_NET * nets)) if pins is None else int(pins)
    reference = Placement(ref_x.astype(np.float64), ref_y.astype(np.float64), orient, fixed_flag.copy())
    design = _assemble(names, width, height, terminal, terminal_ni, rows, reference, name or "gen")
    kind = design.kind
    sites = pin_sites(rng, ref_x, ref_y, width, height, kind == 1, kind == 2, rows.row_height)
    net_start, pin_site = build_nets(rng, sites, n, nets, pins, max_degree)
    pin_dir = np.full(pins, DIR_CODE["I"], dtype=np.int8)
    pin_dir[net_start[:-1]] = DIR_CODE["O"]
    design.net_names = _names("n", nets)
    design.net_start = net_start
    design.pin_node = sites.node[pin_site]
    design.pin_dx = sites.dx[pin_site]
    design.pin_dy = sites.dy[pin_site]
    design.pin_dir = pin_dir
    design.net_weight = np.ones(nets)
    start = _start_placement(design, reference)
    oracle = False
    if src is not None:
        design.source = {"like": Path(like)}
        start.x[shuffled], start.y[shuffled] = src.placement.x[shuffled], src.placement.y[shuffled]
        oracle = bool((src.fixed & (src.kind == 1)).any()) and not shuffle_macros
    out = design.with_placement(start)
    out.generator_params = {  # read by write_generated for <name>.ref.json
        "seed": seed, "like": None if like is None else str(like), "cells": cells, "macros": macros, "pads": pads,
        "utilization": utilization, "nets": nets, "pins": pins, "max_degree": max_degree, "name": out.name,
        "shuffle_macros": bool(shuffle_macros), "macros_shuffled": int(shuffled.sum()) if shuffled is not None else 0,
        "initial_is_oracle": oracle,
    }
    return out, reference


def _assemble(names, width, height, terminal, terminal_ni, rows: Rows, placement: Placement, name: str) -> Design:
    return Design.without_nets(name, names, width, height, terminal, terminal_ni, rows, placement)


def _start_placement(design: Design, reference: Placement) -> Placement:
    """Fixed objects as in the reference, movable ones centred on the core centre."""
    xl, yl, xh, yh = design.core
    mov = ~(design.terminal | reference.fixed_flag)
    x, y = reference.x.copy(), reference.y.copy()
    x[mov] = np.round(0.5 * (xl + xh) - 0.5 * design.width[mov])
    y[mov] = np.round(0.5 * (yl + yh) - 0.5 * design.height[mov])
    return Placement(x, y, reference.orient.copy(), reference.fixed_flag.copy())


def write_generated(out_dir: Path | str, design: Design, reference: Placement, params: dict | None = None) -> Path:
    """Write the Bookshelf design, `<name>.ref.pl` and `<name>.ref.json` (reference HPWL, seed and
    generator parameters, `params` added on top); returns the `.aux` path.

    The reference files are written first and the `.aux` last, so a folder whose `.aux` exists is
    complete.
    """
    from flow.bookshelf import write_design, write_pl
    from flow.bookshelf.text import atomic_write_text
    from flow.metrics import hpwl

    out_dir = Path(out_dir)
    name = design.name
    write_pl(out_dir / f"{name}.ref.pl", design, reference)
    info = {
        "design": name,
        "hpwl": hpwl(design, reference),
        "hpwl_weighted": hpwl(design, reference, weighted=True),
        "nodes": int(design.num_nodes),
        "nets": int(design.num_nets),
        "pins": int(design.num_pins),
        "reference_pl": f"{name}.ref.pl",
    }
    gp = dict(getattr(design, "generator_params", {}))
    if gp:
        info.update(seed=gp.get("seed"), params=gp, initial_is_oracle=bool(gp.get("initial_is_oracle")))
    info.update(params or {})
    atomic_write_text(out_dir / f"{name}.ref.json", json.dumps(info, indent=2) + "\n")
    return write_design(design, out_dir, name)


def generate_to(out_dir: Path | str, **params) -> tuple[Path, dict]:
    """Generate with `params` (see `generate_design`) and write; returns (aux path, ref.json dict)."""
    t0 = time.perf_counter()
    design, reference = generate_design(**params)
    t1 = time.perf_counter()
    record = {k: (str(v) if isinstance(v, Path) else v) for k, v in params.items()}
    record["generate_seconds"] = round(t1 - t0, 3)
    aux = write_generated(out_dir, design, reference, {"params": record, "seed": params.get("seed", 0)})
    info = json.loads((Path(out_dir) / f"{design.name}.ref.json").read_text())
    return aux, info
