"""`flow table --designs D1,D2 --methods M1,M2 --seeds N --out table.csv`."""

from __future__ import annotations

from pathlib import Path

import click

from flow.commands.run import make_config, placed_design, run_options


def _split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _notes(designs: list[str], methods: list[str], kw: dict) -> list[str]:
    """Lines table.md must carry: `initial` is an oracle on a `generate --like` design."""
    from flow.generate.marker import oracle_note
    from flow.locate import find_aux

    if "initial" not in methods:
        return []
    notes = []
    for d in designs:
        aux = find_aux(d, kw["benchmarks"])
        note = oracle_note(aux.parent, aux.stem)
        if note:
            notes.append(f"`initial` on {note}")
    return notes


@click.command()
@click.option("--designs", required=True, help="Comma-separated designs (names or paths).")
@click.option("--methods", required=True, help="Comma-separated methods (see `flow methods`).")
@click.option("--runs", type=click.Path(file_okay=False), default="runs", show_default=True,
              help="Runs folder (what `flow run --out` calls it).")
@click.option("--out", "out_csv", type=click.Path(dir_okay=False), default="table.csv", show_default=True,
              help="CSV to write; table.md and table.tex go beside it.")
@run_options(with_out=False)
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def table(designs: str, methods: str, runs: str, out_csv: str, no_progress: bool, **kw) -> None:
    """Run the missing seeds (in parallel with --jobs), collect metrics.json, write CSV / Markdown / LaTeX.

    --out names the CSV (table.md and table.tex beside it); the runs live in --runs (default runs/).
    std is the sample standard deviation (ddof=1).
    """
    from flow.errors import FlowError
    from flow.tables import build_table

    out_csv = Path(out_csv)
    if out_csv.suffix != ".csv":
        raise FlowError(f"--out must name a .csv file (got {out_csv})")
    kw = {**kw, "out": runs}
    cfg = make_config("initial", kw)
    names = [placed_design(d, kw, _split(methods)) for d in _split(designs)]
    summary, _, ran, paths = build_table(names, _split(methods), cfg, out_csv, jobs=kw["jobs"],
                                         scheduler=kw["scheduler"],
                                         progress=not no_progress, notes=_notes(names, _split(methods), kw))
    failed = [r for r in ran if r.status != "ok"]
    click.echo(f"ran {len(ran)} seeds ({len(failed)} failed); wrote {', '.join(str(p) for p in paths.values())}")
    for r in failed:
        click.echo(f"  failed: {r.design} {r.method} seed{r.seed}: {r.reason}")
    click.echo(paths["md"].read_text())
    if failed:
        raise click.ClickException(f"{len(failed)} seeds failed")
