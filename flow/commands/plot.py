"""`flow plot DESIGN PL -o out.png`: a picture of a placement."""

from __future__ import annotations

import click

from flow.commands.common import benchmarks_option


@click.command()
@click.argument("design")
@click.argument("pl", type=click.Path(dir_okay=False))
@click.option("-o", "--out", "out_png", type=click.Path(dir_okay=False), required=True, help="PNG to write.")
@click.option("--flylines", is_flag=True, help="Draw the nets between macros and pads (sampled when many).")
@click.option("--title", default=None, help="Title line (default: the design name).")
@click.option("--congestion", is_flag=True, help="Draw the RUDY congestion map instead (flow.metrics.congestion).")
@click.option("--gcells", type=click.IntRange(4, 4096), default=None, help="--congestion: g-cells per side.")
@click.option("--tracks", type=click.FloatRange(min=0, min_open=True), default=None,
              help="--congestion: routing tracks per row height in each direction (default 20).")
@benchmarks_option
def plot(design: str, pl: str, out_png: str, flylines: bool, title: str | None, congestion: bool, gcells: int | None,
         tracks: float | None, benchmarks: str | None) -> None:
    """Draw placement PL of DESIGN: core, pads, macros, std-cell density, HPWL and legality in the title."""
    from flow.bookshelf import read_placement
    from flow.bookshelf.locate import load_design
    from flow.metrics import check_legality, hpwl
    from flow.plot import plot_placement

    d = load_design(design, benchmarks)
    p = read_placement(pl, d, require_all=True)
    if congestion:
        from flow.plot import plot_congestion

        click.echo(f"wrote {plot_congestion(d, p, out_png, title=title, gcells=gcells, tracks=tracks)}")
        return
    rep = check_legality(d, p)
    path = plot_placement(d, p, out_png, title=title, flylines=flylines, hpwl=hpwl(d, p), legal=rep.legal)
    click.echo(f"wrote {path}")
