"""Placement pictures: core, pads, macros, std-cell density shading, optional macro flylines.

Vectorised: std cells are one image (a 2D histogram of cell area), macros one PolyCollection,
flylines one LineCollection. matplotlib is imported inside the function (object API, Agg canvas,
no pyplot state) so that importing this module, and `flow --help`, stay fast.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from flow.design import Design, Placement

MAX_LABELS = 40
MAX_FLYLINE_NETS = 2000
MOVABLE_COLOUR = "#e8853a"
FIXED_COLOUR = "#6b6b6b"
PAD_COLOUR = "#2a9d4b"
FLYLINE_COLOUR = "#c2185b"
OVERLAP_COLOUR = "#e3001b"


def _overlapping(x, y, w, h, fixed) -> np.ndarray:
    """Mask of the rectangles that overlap another one (pairs of two fixed objects ignored)."""
    from flow.metrics.legality import _rect_overlap, _self_pairs

    a, b, _ = _self_pairs(np.zeros(len(x), np.int64), x, x + w)
    hit = (_rect_overlap(x, y, w, h, a, b) > 0) & ~(fixed[a] & fixed[b])
    out = np.zeros(len(x), bool)
    out[a[hit]] = True
    out[b[hit]] = True
    return out


def _macro_flylines(design: Design, placement: Placement, max_nets: int, seed: int = 0) -> np.ndarray:
    """(K, 2, 2) segments from each macro net's centroid to its macro / pad pins (nets sampled if many)."""
    from flow.metrics.hpwl import pin_positions

    d = design
    px, py = pin_positions(d, placement)
    keep = np.isin(d.kind[d.pin_node], (1, 2))
    net = d.pin_net[keep]
    x, y = px[keep], py[keep]
    counts = np.bincount(net, minlength=d.num_nets)
    live = np.flatnonzero(counts >= 2)
    if len(live) == 0:
        return np.zeros((0, 2, 2))
    if len(live) > max_nets:
        live = np.sort(np.random.default_rng(seed).choice(live, max_nets, replace=False))
    sel = np.isin(net, live)
    net, x, y = net[sel], x[sel], y[sel]
    cx = np.bincount(net, weights=x, minlength=d.num_nets) / np.maximum(counts, 1)
    cy = np.bincount(net, weights=y, minlength=d.num_nets) / np.maximum(counts, 1)
    return np.stack([np.stack([cx[net], cy[net]], 1), np.stack([x, y], 1)], 1)


def plot_placement(
    design: Design,
    placement: Placement | None,
    out_png: str | Path,
    title: str | None = None,
    flylines: bool = False,
    hpwl: float | None = None,
    legal: bool | str | None = None,
    dpi: int = 150,
) -> Path:
    """Draw `placement` of `design` to `out_png` (written atomically); returns the path.

    `hpwl` and `legal` go into the title; when None they are computed (exact HPWL, full legality check);
    `legal="unchecked"` leaves legality out (a stage before finalize, which checks it once).
    """
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    from flow.metrics.legality import check_legality, validate_placement

    d = design
    p = d.placement if placement is None else placement
    validate_placement(d, p)
    if hpwl is None:
        from flow.metrics.hpwl import hpwl as total_hpwl

        hpwl = total_hpwl(d, p)
    if legal is None:
        legal = check_legality(d, p).legal
    w, h = d.oriented_size(p.orient)
    x, y = p.x, p.y
    xl, yl, xh, yh = d.core
    kind = d.kind
    fixed = d.fixed

    # view: the core and everything placed, with a small margin
    vx0, vy0 = min(xl, float(x.min())), min(yl, float(y.min()))
    vx1, vy1 = max(xh, float((x + w).max())), max(yh, float((y + h).max()))
    pad_m = 0.02 * max(vx1 - vx0, vy1 - vy0)
    vx0, vy0, vx1, vy1 = vx0 - pad_m, vy0 - pad_m, vx1 + pad_m, vy1 + pad_m
    aspect = (vy1 - vy0) / max(vx1 - vx0, 1e-9)
    fig_w = 8.0
    fig = Figure(figsize=(fig_w, min(max(0.85 * fig_w * aspect, 3.0), 14.0) + 0.8), dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_facecolor("white")

    # std cells: exact area density on a grid over the core (cell area in each bin / bin area)
    cells = kind == 0
    if cells.any() and xh > xl and yh > yl:
        from flow.metrics.density import bin_area_map

        nb_x = int(np.clip(np.sqrt(cells.sum()) / 2, 16, 256))
        nb_y = int(np.clip(round(nb_x * (yh - yl) / (xh - xl)), 8, 512))
        hist = bin_area_map(x[cells], y[cells], w[cells], h[cells], (xl, yl, xh, yh), nb_x, nb_y)
        hist /= (xh - xl) * (yh - yl) / (nb_x * nb_y)
        img = np.ma.masked_less_equal(hist.T, 1e-9)
        im = ax.imshow(img, origin="lower", extent=(xl, xh, yl, yh), cmap="Blues", vmin=0.0, vmax=1.0,
                       interpolation="nearest", aspect="auto", zorder=1)
        cb = fig.colorbar(im, ax=ax, fraction=0.035, pad=0.02, extend="max" if hist.max() > 1 + 1e-9 else "neither")
        cb.set_label("std-cell area density", fontsize=8)
        cb.ax.tick_params(labelsize=7)

    ax.add_patch(Rectangle((xl, yl), xh - xl, yh - yl, fill=False, edgecolor="black", linewidth=1.2, zorder=2))

    # macros (every non-cell object that is not a pad): one PolyCollection
    macros = np.flatnonzero(kind == 1)
    n_bad = 0
    if len(macros):
        mx, my, mw, mh = x[macros], y[macros], w[macros], h[macros]
        verts = np.stack([np.stack([mx, my], 1), np.stack([mx + mw, my], 1),
                          np.stack([mx + mw, my + mh], 1), np.stack([mx, my + mh], 1)], 1)
        colours = np.where(fixed[macros], FIXED_COLOUR, MOVABLE_COLOUR)
        lw = 0.6 if len(macros) <= 2000 else 0.2
        ax.add_collection(PolyCollection(verts, facecolors=colours, edgecolors="#3d2410", linewidths=lw,
                                         alpha=0.85, zorder=3))
        bad = _overlapping(mx, my, mw, mh, fixed[macros])
        if bad.any():
            ax.add_collection(PolyCollection(verts[bad], facecolors="none", edgecolors=OVERLAP_COLOUR,
                                             linewidths=1.6, zorder=4))
            n_bad = int(bad.sum())
        if len(macros) <= MAX_LABELS:
            for i in macros:
                ax.text(x[i] + 0.5 * w[i], y[i] + 0.5 * h[i], str(d.node_names[i]), ha="center", va="center",
                        fontsize=6, color="black", zorder=6, clip_on=True)

    # pads: small markers at their centres
    pads = kind == 2
    if pads.any():
        ax.scatter(x[pads] + 0.5 * w[pads], y[pads] + 0.5 * h[pads], s=10 if pads.sum() < 2000 else 2,
                   marker="s", color=PAD_COLOUR, linewidths=0, zorder=4)

    if flylines:
        seg = _macro_flylines(d, p, MAX_FLYLINE_NETS)
        if len(seg):
            few = len(seg) < 1000
            ax.add_collection(LineCollection(seg, colors=FLYLINE_COLOUR, linewidths=0.7 if few else 0.35,
                                             alpha=0.75 if few else 0.35, zorder=5))

    ax.set_xlim(vx0, vx1)
    ax.set_ylim(vy0, vy1)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=7)
    n_mov = int((fixed[macros] == 0).sum()) if len(macros) else 0
    handles = [
        Patch(facecolor=MOVABLE_COLOUR, edgecolor="#3d2410", label=f"movable macros ({n_mov})"),
        Patch(facecolor=FIXED_COLOUR, edgecolor="#3d2410", label=f"fixed objects ({len(macros) - n_mov})"),
        Patch(facecolor=PAD_COLOUR, label=f"pads ({int(pads.sum())})"),
    ]
    if n_bad:
        handles.append(Patch(facecolor="none", edgecolor=OVERLAP_COLOUR, linewidth=1.6,
                             label=f"overlapping macros ({n_bad})"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, -0.06), ncol=4, fontsize=7, frameon=False)
    head = title or d.name
    status = "" if legal == "unchecked" else ("legal" if legal else "ILLEGAL")
    ax.set_title(f"{head}\nHPWL {hpwl:,.0f}   {status}   ({int(cells.sum())} cells, {len(macros)} macros)",
                 fontsize=10, color="black" if legal else "#b00020")
    fig.tight_layout()
    return _save(fig, out_png, dpi)


def _save(fig, out_png: str | Path, dpi: int) -> Path:
    """Write the figure to `out_png` atomically (temporary file, then rename)."""
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.1)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def plot_congestion(design: Design, placement: Placement | None, out_png: str | Path, title: str | None = None,
                    gcells: int | None = None, tracks: float | None = None, dpi: int = 150) -> Path:
    """The RUDY congestion map of a placement (flow.metrics.congestion; 1.0 = at routing capacity), the
    macros outlined, ACE(10 %) and the peak in the title; written atomically."""
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from flow.metrics.congestion import DEFAULT_TRACKS, congestion_maps, congestion_metrics

    d = design
    p = d.placement if placement is None else placement
    maps = congestion_maps(d, p, bins=gcells, tracks=tracks or DEFAULT_TRACKS)
    m = congestion_metrics(maps)
    xl, yl, xh, yh = maps.box
    aspect = (yh - yl) / max(xh - xl, 1e-9)
    fig = Figure(figsize=(7.0, min(max(0.85 * 6.0 * aspect, 3.0), 14.0) + 0.8), dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    im = ax.imshow(maps.congestion.T, origin="lower", extent=(xl, xh, yl, yh), cmap="inferno", vmin=0.0,
                   vmax=max(1.2, float(np.percentile(maps.congestion, 99.5))), interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="RUDY congestion (demand / capacity)")
    w, h = d.oriented_size(p.orient)
    macros = np.flatnonzero(d.macro_mask)
    if len(macros):
        x, y = p.x[macros], p.y[macros]
        quads = np.stack([np.stack([x, y], 1), np.stack([x + w[macros], y], 1),
                          np.stack([x + w[macros], y + h[macros]], 1), np.stack([x, y + h[macros]], 1)], 1)
        ax.add_collection(PolyCollection(quads, facecolors="none", edgecolors="#7fdbff", linewidths=0.5))
    ax.set_xlim(xl, xh)
    ax.set_ylim(yl, yh)
    ax.set_aspect("equal")
    grid = f"{m['gcells']}x{m['gcells']}, {m['tracks']:g} tracks"
    ax.set_title(f"{title or d.name}\nACE(10%) {m['ace_10']:.3f}   peak {m['peak']:.3f}   "
                 f"{m['overflow_gcells_pct']:.2g} % g-cells over   ({grid})", fontsize=9)
    fig.tight_layout()
    return _save(fig, out_png, dpi)
