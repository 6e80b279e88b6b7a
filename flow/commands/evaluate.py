"""`flow eval DESIGN PL`: exact HPWL, legality, displacement and density overflow of a placement."""

from __future__ import annotations

import json

import click

from flow.commands.common import benchmarks_option

ILLEGAL_EXIT = 2  # `flow eval`'s exit status for an illegal placement (scripts may rely on it)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:,.1f}" if abs(v) >= 100 else f"{v:.4g}"
    return str(v)


def format_report(m: dict) -> str:
    """A human-readable report of an `evaluate()` dict."""
    lines = [
        f"design               {m['design']}  ({m['num_nodes']} nodes: {m['num_cells']} cells, "
        f"{m['num_macros']} macros ({m['num_movable_macros']} movable), {m['num_pads']} pads; "
        f"{m['num_nets']} nets, {m['num_pins']} pins)",
        f"hpwl                 {_fmt(m['hpwl'])}",
        f"hpwl_weighted        {_fmt(m['hpwl_weighted'])}   (.wts net weights)",
        f"macro_hpwl           {_fmt(m['macro_hpwl'])}   (macro-level, as MaskPlace / WireMask-BBO report it)",
        f"density_overflow     {m['density_overflow']:.4f}   ({m['density_bins']}x{m['density_bins']} bins, "
        "target density 1.0)",
        f"legal                {'yes' if m['legal'] else 'NO'}",
    ]
    areas = m["violation_areas"]
    area_of = {
        "outside_core": areas["outside_core"],
        "cell_cell_overlaps": areas["cell_cell_overlap"],
        "cell_macro_overlaps": areas["cell_macro_overlap"],
        "macro_macro_overlaps": areas["macro_macro_overlap"],
    }
    for k, v in m["violations"].items():
        extra = f"   area {_fmt(area_of[k])}" if k in area_of and v else ""
        if k == "fixed_moved" and v:
            extra = f"   max {_fmt(m['fixed_moved_max'])}"
        lines.append(f"  {k:21s}{v}{extra}")
    if m["overlap_truncated"]:
        lines.append("  (too many overlaps to list them all: overlap counts and areas are lower bounds)")
    if m["fixed_fixed_overlaps"]:
        lines.append(f"  fixed-fixed overlaps in the design itself: {m['fixed_fixed_overlaps']} (not counted)")
    if m["macros_off_grid"]:
        lines.append(f"  movable macros off the row / site grid: {m['macros_off_grid']} (informational)")
    for k, names in m["examples"].items():
        shown = ", ".join(" / ".join(map(str, e[:2])) if isinstance(e, list) else e for e in names[:5])
        lines.append(f"  e.g. {k}: {shown}")
    if m["displacement_total"] is not None:
        lines.append(
            f"displacement         total {_fmt(m['displacement_total'])}, max {_fmt(m['displacement_max'])}"
            f"   (movable nodes, Manhattan, vs --reference)"
        )
        lines.append(
            f"macro displacement   total {_fmt(m['macro_displacement_total'])}, "
            f"max {_fmt(m['macro_displacement_max'])}"
        )
    c = m.get("congestion")
    if c:
        lines += [
            f"congestion (RUDY)    ACE(10%) {c['ace_10']:.4f}   peak {c['peak']:.4f}   overflow {c['overflow']:.4g} "
            f"of the demand, {c['overflow_gcells_pct']:.3g} % of g-cells above capacity",
            f"  ACE 0.5/1/2/5 %    {c['ace_0_5']:.4f} / {c['ace_1']:.4f} / {c['ace_2']:.4f} / {c['ace_5']:.4f}"
            f"   ({c['gcells']}x{c['gcells']} g-cells, {c['tracks']:g} tracks per row height each way, macros "
            f"block {100 * c['macro_blockage']:g} %); pin density peak {c['pin_density_peak']:.3g}x its mean",
        ]
    return "\n".join(lines)


@click.command("eval")
@click.argument("design")
@click.argument("pl", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
@click.option("--reference", type=click.Path(dir_okay=False), default=None,
              help="A .pl to measure displacement against (every node listed).")
@click.option("--bins", type=click.IntRange(1, 8192), default=None,
              help="Bins per side of the density grid (default: from the design size, at most 512).")
@click.option("--gcells", type=click.IntRange(4, 4096), default=None,
              help="G-cells per side of the congestion grid (default: about 4 rows tall).")
@click.option("--tracks", type=click.FloatRange(min=0, min_open=True), default=20.0, show_default=True,
              help="Routing tracks per row height in each direction (Bookshelf has no layers: an assumption).")
@click.option("--no-fail", is_flag=True, help="Exit 0 for an illegal placement too.")
@benchmarks_option
def eval_cmd(design: str, pl: str, as_json: bool, reference: str | None, bins: int | None, gcells: int | None,
             tracks: float, no_fail: bool, benchmarks: str | None) -> None:
    """Exact HPWL, legality, displacement and density overflow of placement PL of DESIGN.

    Exits 0 for a legal placement, 2 for an illegal one (after the report; --no-fail: 0), 1 for bad input.
    """
    from flow.bookshelf import read_placement
    from flow.bookshelf.locate import load_design
    from flow.metrics import evaluate

    d = load_design(design, benchmarks)
    p = read_placement(pl, d, require_all=True)
    ref = read_placement(reference, d, require_all=True) if reference else None
    m = evaluate(d, p, reference=ref, bins=bins, gcells=gcells, tracks=tracks)
    m["placement"] = str(pl)
    if as_json:
        click.echo(json.dumps(m, indent=2))
    else:
        click.echo(format_report(m))
    if not m["legal"] and not no_fail:
        raise click.exceptions.Exit(ILLEGAL_EXIT)
