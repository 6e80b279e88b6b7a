"""`flow table --designs D1,D2 --methods M1,M2 --seeds N --out table.csv`."""

from __future__ import annotations

from pathlib import Path

import click

from flow.commands.common import method_option, metrics_option, split_list, table_metrics
from flow.commands.run import make_config, oracle_notes, placed_design, run_options
from flow.presets.definitions import PRESETS

PRESET_NAMES = list(PRESETS)


def _preset(name: str, designs: str | None, methods: str | None, runs: str, out_csv: str, no_progress: bool,
            kw: dict, metrics: tuple[str, ...]) -> None:
    """`flow table --preset NAME`: `flow paper NAME` with the table's options (its defaults for the rest)."""
    from click.core import ParameterSource

    from flow.commands.paper import default_out, run_paper
    from flow.presets.run import Training

    if methods:
        raise click.UsageError("--preset names its own methods: leave out --methods (flow paper NAME --list)")
    ctx = click.get_current_context()
    given = {k: ctx.get_parameter_source(k) != ParameterSource.DEFAULT for k in ("seeds", "out_csv")}
    out = Path(out_csv) if given["out_csv"] else default_out(name, runs)
    run_paper(name, {**kw, "out": runs}, designs=designs, columns=None, seeds=kw["seeds"] if given["seeds"] else None,
              out_csv=out, method_options={}, baselines=None, checkpoints=None, training=Training(),
              progress=not no_progress, metrics=metrics)


@click.command()
@click.option("--designs", default=None, help="Comma-separated designs (names or paths).")
@click.option("--methods", default=None, help="Comma-separated methods (see `flow methods`).")
@click.option("--preset", type=click.Choice(PRESET_NAMES), default=None,
              help="One of the paper's experiments, as `flow paper NAME` (there: its training and column options).")
@click.option("--runs", type=click.Path(file_okay=False), default="runs", show_default=True,
              help="Runs folder (what `flow run --out` calls it).")
@click.option("--out", "out_csv", type=click.Path(dir_okay=False), default="table.csv", show_default=True,
              help="CSV to write; table.md and table.tex go beside it.")
@run_options(with_out=False)
@method_option
@metrics_option
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def table(designs: str | None, methods: str | None, preset: str | None, runs: str, out_csv: str,
          metrics: str, no_progress: bool, **kw) -> None:
    """Run the missing seeds (in parallel with --jobs), collect metrics.json, write CSV / Markdown / LaTeX.

    --out names the CSV (table.md and table.tex beside it); the runs live in --runs (default runs/).
    std is the sample standard deviation (ddof=1). --preset runs one of the paper's experiments instead
    (`flow paper NAME`; --designs and --seeds make it smaller).
    """
    from flow.errors import FlowError
    from flow.tables import build_table

    wanted = table_metrics(metrics)
    if preset:
        return _preset(preset, designs, methods, runs, out_csv, no_progress, kw, wanted)
    if not designs or not methods:
        raise click.UsageError("--designs and --methods are required (or --preset NAME)")
    out_csv = Path(out_csv)
    if out_csv.suffix != ".csv":
        raise FlowError(f"--out must name a .csv file (got {out_csv})")
    kw = {**kw, "out": runs}
    cfg = make_config("initial", kw)
    method_list = split_list(methods)
    names = [placed_design(d, kw, method_list) for d in split_list(designs)]
    summary, _, ran, paths = build_table(names, method_list, cfg, out_csv, jobs=kw["jobs"], scheduler=kw["scheduler"],
                                         progress=not no_progress,
                                         notes=oracle_notes(names, method_list, kw["benchmarks"]), metrics=wanted)
    failed = [r for r in ran if r.status != "ok"]
    click.echo(f"ran {len(ran)} seeds ({len(failed)} failed); wrote {', '.join(str(p) for p in paths.values())}")
    for r in failed:
        click.echo(f"  failed: {r.design} {r.method} seed{r.seed}: {r.reason}")
    click.echo(paths["md"].read_text())
    if failed:
        raise click.ClickException(f"{len(failed)} seeds failed")
