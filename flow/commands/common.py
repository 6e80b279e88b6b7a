"""Options shared by several commands."""

from __future__ import annotations

import click

benchmarks_option = click.option(
    "--benchmarks",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder searched for designs given by name (default: $FLOW_BENCHMARKS).",
)
