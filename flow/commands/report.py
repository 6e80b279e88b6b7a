"""`flow report RUNS_OR_TABLE -o report.html`."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("source", type=click.Path(exists=True))
@click.option("-o", "--out", "out", type=click.Path(dir_okay=False), default="report.html", show_default=True,
              help="The HTML file to write.")
@click.option("--runs", type=click.Path(file_okay=False, exists=True), default=None,
              help="Runs folder of a table (default: runs/ beside the table, else ./runs).")
@click.option("--design", "designs", multiple=True, type=click.Path(exists=True),
              help="A design's .aux or folder, where neither the runs' parent (design/), <runs>/_mms/ nor "
                   "FLOW_BENCHMARKS holds it (repeatable); needed for the HPWL of the early stages.")
@click.option("--images-beside", is_flag=True,
              help="Write the pictures into OUT_STEM_files/ beside the report instead of embedding them.")
@click.option("--benchmarks", type=click.Path(file_okay=False), default=None, help="Benchmarks folder "
              "(default $FLOW_BENCHMARKS).")
def report(source: str, out: str, runs: str | None, designs: tuple[str, ...], images_beside: bool,
           benchmarks: str | None) -> None:
    """One HTML page about a runs folder or a table (folder or CSV from `flow table`).

    The page is self-contained: CSS inline, no scripts, every picture embedded as a base64 data URI
    (no external files or assets; --images-beside writes them beside it instead). It shows what was
    run, the table as in table.md with the paper's figures beside, per design the final placement of
    each method's best seed side by side, per method one seed's stages (sample -> legalize -> place ->
    final) with each stage's HPWL and time, MacroDiff+ denoising GIFs where recorded, failures with
    their reasons, and the versions and input hashes from metrics.json. Pictures a run did not draw
    (--no-plots) are drawn here from its placement files.
    """
    from flow.report import build_report

    rep = build_report(Path(source), Path(out), runs=Path(runs) if runs else None, hints=[Path(d) for d in designs],
                       images_beside=images_beside, benchmarks=benchmarks)
    where = "beside it" if images_beside else "embedded"
    click.echo(f"wrote {rep.path} ({rep.seeds} seeds, {rep.images} pictures {where}, "
               f"{rep.path.stat().st_size / 1e6:.1f} MB)")
    for note in rep.notes:
        click.echo(f"  note: {note}")
