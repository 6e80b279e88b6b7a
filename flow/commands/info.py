"""`flow info DESIGN`."""

from __future__ import annotations

import json

import click

from flow.commands.common import benchmarks_option


@click.command()
@click.argument("design")
@benchmarks_option
@click.option(
    "--json", "as_json", is_flag=True, help="Print JSON (keys: nodes terminals macros pads cells nets pins rows ...)."
)
@click.option("--allow-missing", is_flag=True, help="Accept a design without .nets / .pl (ISPD2005 partial copies).")
def info(design: str, benchmarks: str | None, as_json: bool, allow_missing: bool) -> None:
    """Print a design's node, net, pin and row counts, core box and utilization."""
    from flow.bookshelf.locate import load_design
    from flow.metrics.summary import summary

    s = summary(load_design(design, benchmarks, allow_missing=allow_missing))
    if as_json:
        click.echo(json.dumps(s, indent=2))
        return
    for k, v in s.items():
        click.echo(f"{k:20s} {v}")
