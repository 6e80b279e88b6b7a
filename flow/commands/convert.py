"""`flow convert mms ISPD2005_AUX --out DIR`."""

from __future__ import annotations

import click


@click.group()
def convert() -> None:
    """Convert designs between benchmark variants."""


@convert.command("mms")
@click.argument("aux", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Output folder.")
def mms(aux: str, out_dir: str) -> None:
    """ISPD2005 -> MMS: in-core terminals become movable macros, other terminals 0x0 fixed pads."""
    from flow.bookshelf import read_design
    from flow.ispd2005.mms import convert_mms

    design = read_design(aux, allow_missing=True)
    if not design.num_nets:
        click.echo(f"note: {aux} has no .nets; writing .nodes, .pl and .scl only", err=True)
    for path in convert_mms(design, out_dir):
        click.echo(str(path))
