"""Options shared by several commands."""

from __future__ import annotations

import click

benchmarks_option = click.option(
    "--benchmarks",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder searched for designs given by name (default: $FLOW_BENCHMARKS).",
)


def split_list(text: str | None) -> list[str]:
    """A comma-separated option as its non-empty, stripped items (`"a, b,"` -> `["a", "b"]`)."""
    return [t.strip() for t in (text or "").split(",") if t.strip()]
