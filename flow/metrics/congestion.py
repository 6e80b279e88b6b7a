"""Routability: RUDY congestion (Spindler and Johannes, DATE 2007) on a g-cell grid, and the contest metrics.

Each net spreads its wire demand uniformly over its pins' bounding box: in a g-cell it overlaps by area A,
a net of box width W and height H adds ``wt * A / H`` of horizontal wire and ``wt * A / W`` of vertical
wire (so the whole net adds W horizontally and H vertically), ``wt`` being RISA's mean-wirelength weight
of its pin count (1 up to 3 pins, 2.7933 from 46; ``WIRING_WEIGHTS``). A tolerance of 1e-6 is added to
the box's upper edges, so a net whose pins share an x (or a y) is a thin box, not a division by zero.
This is DREAMPlace's RUDY operator (``dreamplace/ops/rudy``), whose parameters map as: ``num_bins_x/y``
= ``bins``, ``unit_horizontal_capacity`` = ``tracks / row_height`` (and vertical alike), net weights 1;
its CPU kernel measures bins from the origin, so the check against it shifts the core to (0, 0).

Capacity: Bookshelf has no routing layers, so a g-cell of area a offers ``tracks / row_height * a`` of
wire in each direction (``tracks`` routing tracks per row height and direction: 20 by default, about
DREAMPlace's unit capacities for ISPD2005, 1.5625 and 1.45 per unit with 12-unit rows = 18.75 and 17.4),
less ``macro_blockage`` (0.5: the macros take the lower half of the metal stack) of the share a macro or
fixed block covers. Utilization = demand / capacity per direction; a g-cell's congestion is the larger
of the two (DREAMPlace's infinity norm).

Metrics (the ISPD 2011 / DAC 2012 routability contests' ACE on g-cells): ``ace`` x = mean congestion of
the x % most congested g-cells for x in 0.5, 1, 2, 5, 10 (``ace_10`` the headline figure), ``peak`` the
largest, ``overflow`` the share of all wire demand above capacity, ``overflow_gcells_pct`` the share of
g-cells above capacity; pin density (RUDY's pin term): pins per g-cell area, ``pin_density_peak`` its
peak over its mean. One vectorised pass: a net's demand is the outer product of its x and y overlaps,
so each map is one sparse matrix product over the nets (no per-net Python loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse

from flow.design import Design, Placement
from flow.errors import FlowError
from flow.metrics.hpwl import pin_positions

TOLERANCE = 1e-6
ACE_PERCENTS = (0.5, 1.0, 2.0, 5.0, 10.0)
DEFAULT_TRACKS = 20.0
DEFAULT_MACRO_BLOCKAGE = 0.5
# RISA's mean-wirelength weight by pin count (DREAMPlace's netWiringDistributionMapWeight): index = pins
_STEPS = [(3, 1.0), (4, 1.0828), (5, 1.1536), (6, 1.2206), (7, 1.2823), (8, 1.3385), (9, 1.3991), (10, 1.4493),
          (15, 1.6899), (20, 1.8924), (25, 2.0743), (30, 2.2334), (35, 2.3892), (40, 2.5356), (45, 2.6625)]


def wiring_weight(pins: np.ndarray) -> np.ndarray:
    """RISA's weight of a net of ``pins`` pins (1.0 up to 3 pins, 2.7933 beyond 45)."""
    edges = np.array([k for k, _ in _STEPS])
    values = np.array([v for _, v in _STEPS] + [2.7933])
    return values[np.searchsorted(edges, np.asarray(pins), side="left")]


@dataclass
class CongestionMaps:
    """Per-g-cell horizontal / vertical utilization, congestion (their max), pin density, and the grid."""

    horizontal: np.ndarray  # [bins_x, bins_y]
    vertical: np.ndarray
    congestion: np.ndarray
    pin_density: np.ndarray
    capacity: np.ndarray  # wire capacity of each g-cell, per direction
    box: tuple[float, float, float, float]
    tracks: float
    macro_blockage: float


def default_gcells(design: Design) -> int:
    """G-cells per side: about 4 rows tall, a power of two between 16 and 256."""
    rows = max(1.0, (design.core[3] - design.core[1]) / max(design.rows.row_height, 1e-9))
    return int(min(256, max(16, 2 ** int(np.ceil(np.log2(rows / 4.0))))))


def gcell_of(box, shape: tuple[int, int], x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The g-cell (column, row) of each point on a ``shape`` grid over ``box`` (clipped to the grid)."""
    nbx, nby = shape
    ix = np.floor((np.asarray(x) - box[0]) / ((box[2] - box[0]) / nbx)).astype(np.int64)
    iy = np.floor((np.asarray(y) - box[1]) / ((box[3] - box[1]) / nby)).astype(np.int64)
    return np.clip(ix, 0, nbx - 1), np.clip(iy, 0, nby - 1)


def _overlaps(lo: np.ndarray, hi: np.ndarray, start: float, size: float, nbins: int) -> sparse.csr_matrix:
    """[nets, nbins] sparse matrix of each interval's overlap with each bin (bins clipped to the grid)."""
    i0 = np.clip(np.floor((lo - start) / size).astype(np.int64), 0, nbins - 1)
    i1 = np.clip(np.floor((hi - start) / size).astype(np.int64), i0, nbins - 1)
    count = i1 - i0 + 1
    row = np.repeat(np.arange(len(lo)), count)
    col = i0[row] + (np.arange(len(row)) - np.repeat(np.cumsum(count) - count, count))
    b0 = start + col * size
    ov = np.minimum(hi[row], b0 + size) - np.maximum(lo[row], b0)
    return sparse.csr_matrix((np.clip(ov, 0.0, None), (row, col)), shape=(len(lo), nbins))


def rudy_demand(px: np.ndarray, py: np.ndarray, net_start: np.ndarray, box, bins_x: int, bins_y: int,
                net_weight: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical RUDY wire demand [bins_x, bins_y] of the CSR nets over pins (px, py)."""
    deg = np.diff(net_start)
    live = deg >= 1
    s = net_start[:-1][live]
    xl, yl, xh, yh = box
    x0, x1 = np.minimum.reduceat(px, s), np.maximum.reduceat(px, s) + TOLERANCE
    y0, y1 = np.minimum.reduceat(py, s), np.maximum.reduceat(py, s) + TOLERANCE
    wt = wiring_weight(deg[live])
    if net_weight is not None:
        wt = wt * net_weight[live]
    ox = _overlaps(x0, x1, xl, (xh - xl) / bins_x, bins_x)
    oy = _overlaps(y0, y1, yl, (yh - yl) / bins_y, bins_y)
    horizontal = (ox.T @ sparse.diags(wt / (y1 - y0)) @ oy).toarray()
    vertical = (ox.T @ sparse.diags(wt / (x1 - x0)) @ oy).toarray()
    return horizontal, vertical


def congestion_maps(design: Design, placement: Placement | None = None, *, bins: int | None = None,
                    tracks: float = DEFAULT_TRACKS, macro_blockage: float = DEFAULT_MACRO_BLOCKAGE) -> CongestionMaps:
    """RUDY utilization maps of a placement (see the module docstring for the model and its assumptions)."""
    from flow.metrics.density import bin_area_map

    if not tracks > 0 or not 0.0 <= macro_blockage <= 1.0:
        raise FlowError(f"congestion: tracks must be > 0 and macro_blockage in [0, 1] (got {tracks}, {macro_blockage})")
    d = design
    p = d.placement if placement is None else placement
    nb = int(bins) if bins else default_gcells(d)
    box = tuple(float(v) for v in d.core)
    px, py = pin_positions(d, p)
    h_dem, v_dem = rudy_demand(px, py, d.net_start, box, nb, nb)
    gw, gh = (box[2] - box[0]) / nb, (box[3] - box[1]) / nb
    w, h = d.oriented_size(p.orient)
    blocks = (d.macro_mask | (d.fixed & ~d.pad_mask)) & ~d.terminal_ni
    covered = np.minimum(bin_area_map(p.x[blocks], p.y[blocks], w[blocks], h[blocks], box, nb, nb), gw * gh)
    cap = tracks / d.rows.row_height * (gw * gh - macro_blockage * covered)
    cap = np.maximum(cap, 1e-12)
    horizontal, vertical = h_dem / cap, v_dem / cap
    inside = (px >= box[0]) & (px <= box[2]) & (py >= box[1]) & (py <= box[3])
    ix, iy = gcell_of(box, (nb, nb), px[inside], py[inside])
    pins = np.bincount(ix * nb + iy, minlength=nb * nb).reshape(nb, nb) / (gw * gh)
    return CongestionMaps(horizontal, vertical, np.maximum(horizontal, vertical), pins, cap, box, tracks,
                          macro_blockage)


def ace_key(percent: float) -> str:
    """The metrics key of ACE(percent): ace_0_5, ace_1, ..., ace_10."""
    return "ace_" + f"{percent:g}".replace(".", "_")


def congestion_metrics(maps: CongestionMaps) -> dict:
    """ACE(x) for x in ACE_PERCENTS, peak, overflow (share of demand above capacity), share of g-cells
    above capacity, the contest's RC-style mean of ACE(0.5, 1, 2, 5), and the pin-density peak / mean."""
    c = np.sort(maps.congestion.ravel())[::-1]
    out = {ace_key(x): float(c[: max(1, int(np.ceil(len(c) * x / 100)))].mean()) for x in ACE_PERCENTS}
    cap = maps.capacity
    demand = (maps.horizontal + maps.vertical) * cap
    excess = (np.clip(maps.horizontal - 1.0, 0, None) + np.clip(maps.vertical - 1.0, 0, None)) * cap
    pins = maps.pin_density
    out.update(peak=float(c[0]), overflow=float(excess.sum() / max(demand.sum(), 1e-30)),
               overflow_gcells_pct=float(100.0 * (maps.congestion > 1.0).mean()),
               ace_mean_0_5_to_5=float(np.mean([out["ace_0_5"], out["ace_1"], out["ace_2"], out["ace_5"]])),
               pin_density_peak=float(pins.max() / max(pins.mean(), 1e-30)),
               gcells=int(maps.congestion.shape[0]), tracks=maps.tracks, macro_blockage=maps.macro_blockage)
    return out


def congestion(design: Design, placement: Placement | None = None, *, bins: int | None = None,
               tracks: float = DEFAULT_TRACKS, macro_blockage: float = DEFAULT_MACRO_BLOCKAGE) -> dict:
    """The congestion metrics of a placement (``congestion_metrics`` of ``congestion_maps``)."""
    return congestion_metrics(congestion_maps(design, placement, bins=bins, tracks=tracks,
                                              macro_blockage=macro_blockage))
