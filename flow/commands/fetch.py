"""`flow fetch ispd2005 [--designs adaptec1,...] [--dest DIR] [--base-url URL] [--sha256 FILE]`."""

from __future__ import annotations

from pathlib import Path

import click

from flow.commands.common import split_list


@click.group()
def fetch() -> None:
    """Download public benchmark suites (needs internet)."""


@fetch.command("ispd2005")
@click.option("--designs", default=None, help="Comma-separated designs (default: all eight).")
@click.option("--dest", type=click.Path(file_okay=False), default="flow-benchmarks", show_default=True,
              help="Folder to fill: DEST/ispd2005/<design>/ (originals) and .../<design>/mms/ (MMS form).")
@click.option("--base-url", default=None, help="Contest folder URL (default: the ispd.cc contest folder).")
@click.option("--sha256", "sha256", type=click.Path(dir_okay=False, exists=True), default=None,
              help="sha256sum-style file of the archives' checksums; every archive must match.")
@click.option("--timeout", type=float, default=60.0, show_default=True, help="Network timeout per read (s).")
@click.option("--force", is_flag=True, help="Fetch again designs already in DEST.")
def ispd2005(designs: str | None, dest: str, base_url: str | None, sha256: str | None, timeout: float,
             force: bool) -> None:
    """Download the ISPD2005 contest archives, verify and unpack them, convert each to its MMS form,
    and print where $FLOW_BENCHMARKS should point."""
    from flow.ispd2005.fetch import fetch_design, read_sums
    from flow.ispd2005.sources import BASE_URL, DESIGNS, archive_url

    names = split_list(designs) if designs else list(DESIGNS)
    if not names:
        raise click.BadParameter(f"no design named in {designs!r}", param_hint="--designs")
    for d in names:
        archive_url(d)  # unknown names fail before anything is downloaded
    sums = read_sums(Path(sha256)) if sha256 else None
    root = Path(dest)
    for d in names:
        fetch_design(d, root, base_url or BASE_URL, sums, force, say=click.echo, timeout=timeout)
    click.echo(f"export FLOW_BENCHMARKS={root.resolve()}")
    click.echo(f"(then `flow run {names[0]}` finds {root / 'ispd2005' / names[0]} and places its MMS form)")
