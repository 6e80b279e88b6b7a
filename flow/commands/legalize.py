"""`flow legalize-macros DESIGN PL --out OUT.pl`: remove macro overlaps with minimal displacement."""

from __future__ import annotations

import json

import click

from flow.commands.common import benchmarks_option


@click.command("legalize-macros")
@click.argument("design")
@click.argument("pl", type=click.Path(exists=True, dir_okay=False))
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Legalized .pl to write.")
@benchmarks_option
@click.option("--json", "as_json", is_flag=True, help="Print the displacement figures as JSON.")
def legalize_macros(design: str, pl: str, out: str, benchmarks: str | None, as_json: bool) -> None:
    """Legalize the movable macros of PL (a full or macros-only .pl) on DESIGN's rows and sites.

    Nodes PL does not list keep the design's own positions. Fixed macros and fixed objects in the
    core are obstacles. Writes every node to OUT; std cells are left where they were.
    """
    from pathlib import Path

    from flow.bookshelf import read_placement, write_pl
    from flow.bookshelf.locate import load_design
    from flow.macrolegal import legalize_macros as run

    d = load_design(design, benchmarks)
    placement = read_placement(Path(pl), d, require_all=False)
    res = run(d, placement)
    write_pl(Path(out), d.with_placement(res.placement), res.placement)
    info = {"design": d.name, "macros": int((d.with_placement(placement).macro_mask).sum()), **res.to_dict()}
    info["out"] = str(out)
    if as_json:
        click.echo(json.dumps(info, indent=2))
    else:
        click.echo(
            f"{d.name}: {res.moved} macros moved, displacement total {res.displacement_total:.6g} "
            f"max {res.displacement_max:.6g} ({res.seconds:.2f} s) -> {out}"
        )
