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
    """ISPD2005 -> MMS: in-core terminals become movable macros, other terminals 0x0 fixed pads.

    The counts are checked against the paper's MMS design of the same name (a warning when they differ)."""
    from flow.bookshelf import read_design
    from flow.ispd2005.mms import convert_mms, count_mismatch, rule_macros

    design = read_design(aux, allow_missing=True)
    if not design.num_nets:
        click.echo(f"note: {aux} has no .nets; writing .nodes, .pl and .scl only", err=True)
    macro = rule_macros(design)
    macros, pads = int(macro.sum()), int((design.terminal & ~macro).sum())
    click.echo(f"{design.name}: {macros} movable macros, {pads} fixed pads", err=True)
    warn = count_mismatch(design.name, macros, pads)
    if warn:
        click.echo(f"warning: {warn}", err=True)
    for path in convert_mms(design, out_dir, macro):
        click.echo(str(path))
