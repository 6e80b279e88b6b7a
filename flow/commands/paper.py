"""`flow paper NAME`: one of the paper's experiments (table1, ablation-noise, ablation-branches,
ablation-guidance, runtime) run and tabulated beside the paper's figures; `flow table --preset NAME` is the same."""

from __future__ import annotations

from pathlib import Path

import click
from click.core import ParameterSource

from flow.commands.common import parse_method_options, split_list, table_metrics
from flow.commands.run import make_config, placed_design, run_options
from flow.presets.definitions import PRESETS


def describe(name: str, metrics: tuple[str, ...] = ("hpwl",)) -> str:
    """The preset's definition as text (`flow paper NAME --list`), with the metrics `--metrics` adds."""
    p = PRESETS[name].with_metrics(metrics)
    lines = [f"{p.name}: {p.title} ({p.paper_table}); designs {', '.join(p.designs)}; {p.seeds} seeds; "
             f"metrics {', '.join(p.metrics)}", f"  {p.description}"]
    for v in p.variants:
        run = v.method + (f"@{v.tag}" if v.tag else "") if v.method else "(the paper's figures only)"
        extra = "".join([f" options {v.options}" if v.options else "", f" checkpoint {v.checkpoint}.pt"
                         if v.checkpoint else "", f" at most {v.seeds} seed(s)" if v.seeds else "",
                         f"; paper: {v.paper}" if v.paper else "; not in the paper"])
        lines.append(f"  - {v.column}: {run}{extra}")
    return "\n".join(lines)


def run_paper(name: str, kw: dict, *, designs: str | None, columns: str | None, seeds: int | None,
              out_csv: Path, method_options: dict, baselines: str | None, checkpoints: str | None,
              training, progress: bool, metrics: tuple[str, ...] = ("hpwl",)) -> None:
    """What `flow paper` and `flow table --preset` do once their options are read (`metrics`: flow table's
    --metrics; congestion adds its column to the preset's own metrics)."""
    from flow.errors import FlowError
    from flow.presets.plan import PresetChoice, default_baselines
    from flow.presets.run import run_preset
    from flow.stages.plan import design_pairs

    preset = PRESETS[name].with_metrics(metrics)
    cols = split_list(columns) or preset.columns()
    for c in cols:
        preset.variant(c)  # an unknown column fails here, before anything runs
    refs = split_list(designs) or list(preset.designs)
    methods = [v.method for v in map(preset.variant, cols) if v.method]
    placed = [placed_design(d, kw, methods) for d in refs]
    pairs = design_pairs(placed, kw["benchmarks"])
    runs = Path(kw["out"])
    choice = PresetChoice(cols, seeds or preset.seeds, method_options,
                          baselines or default_baselines(kw["benchmarks"]),
                          Path(checkpoints) if checkpoints else runs / "checkpoints")
    if not training.data:
        training.data = [runs / "data" / "synth"]
    res = run_preset(preset, pairs, make_config("initial", kw), choice, out_csv, training, jobs=kw["jobs"],
                     scheduler=kw["scheduler"], progress=progress, echo=lambda s: click.echo(s, err=True))
    failed = [r for r in res.ran if r.status != "ok"]
    click.echo(f"ran {len(res.ran)} seeds ({len(failed)} failed); wrote "
               f"{', '.join(str(p) for p in res.paths.values())}")
    for r in failed:
        click.echo(f"  failed: {r.design} {r.method} seed{r.seed}: {r.reason}")
    click.echo(res.paths["md"].read_text())
    _write_report(res.paths["csv"], pairs, kw["benchmarks"])
    if failed:
        raise FlowError(f"{len(failed)} seeds failed")


def _write_report(table_csv: Path, pairs: list[tuple[str, str]], benchmarks: str | None) -> None:
    """The preset's HTML page (`flow report`) beside its table, when any seed ran."""
    from flow.bookshelf.locate import find_aux
    from flow.errors import FlowError
    from flow.report.build import build_report

    try:
        hints = [find_aux(p, benchmarks) for _, p in pairs]
        rep = build_report(table_csv, table_csv.parent / "report.html", hints=hints, benchmarks=benchmarks)
    except FlowError as exc:  # no seed folder yet (e.g. every cell skipped): the table stands alone
        click.echo(f"no report: {exc}", err=True)
        return
    click.echo(f"report: {rep.path}")


def default_out(name: str, runs: str) -> Path:
    return Path(runs) / "_tables" / name / "table.csv"


@click.command()
@click.argument("name", type=click.Choice(list(PRESETS)))
@click.option("--designs", default=None, help="Comma-separated designs (default: the paper's, see --list).")
@click.option("--columns", default=None, help="Comma-separated columns to run (default: all, see --list).")
@click.option("--runs", type=click.Path(file_okay=False), default="runs", show_default=True, help="Runs folder.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Table folder: table.csv/.seeds.csv/.md/.tex/.json (default <runs>/_tables/NAME/).")
@click.option("--method-option", "method_option", multiple=True, metavar="KEY=VALUE",
              help="A MacroDiff+ method option for every model column (steps=5, guidance_steps=10); repeatable.")
@click.option("--baselines", type=click.Path(file_okay=False), default=None,
              help="Folder with chipdiffusion-iccad04/<design>.macros.pl (default $FLOW_BASELINES, else "
                   "baselines/ beside the benchmarks).")
@click.option("--checkpoints", type=click.Path(file_okay=False), default=None,
              help="Folder of the ablation checkpoints <name>.pt (default <runs>/checkpoints).")
@click.option("--train", is_flag=True, help="Train the missing checkpoints (and those short of --train-steps).")
@click.option("--train-steps", type=click.IntRange(min=1), default=200, show_default=True,
              help="Training budget of each checkpoint (total optimizer steps; a small default for CPUs).")
@click.option("--train-data", multiple=True, type=click.Path(file_okay=False),
              help="Training dataset folder, repeatable (default <runs>/data/synth, built when missing).")
@click.option("--metrics", "metrics", default="hpwl", show_default=True,
              help="Comma-separated, as flow table's: hpwl (the preset's own metrics, always), congestion (adds the "
                   "RUDY top-10 % ACE column, mean and std over the seeds).")
@click.option("--list", "show", is_flag=True, help="Print the preset's definition and exit.")
@run_options(with_out=False)
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def paper(name: str, designs, columns, runs, out_dir, method_option, baselines, checkpoints, train, train_steps,
          train_data, metrics, show, no_progress, **kw) -> None:
    """Run one of the paper's experiments and tabulate it beside the paper's own figures.

    The preset names the designs, columns (methods or method variants), seeds and metrics; --designs,
    --columns and --seeds make a small version (e.g. --designs ibm01 --seeds 1); --metrics hpwl,congestion adds
    flow table's congestion column (top-10 % ACE, mean ± std over the seeds). The ablation-noise and
    ablation-branches presets need one checkpoint per model switch: missing ones fail with the
    `macrodiff train` commands, or are trained with --train (budget --train-steps).
    """
    from flow.presets.run import Training

    wanted = table_metrics(metrics)
    if show:
        click.echo(describe(name, wanted))
        return
    ctx = click.get_current_context()
    seeds = kw["seeds"] if ctx.get_parameter_source("seeds") != ParameterSource.DEFAULT else None
    out_csv = Path(out_dir) / "table.csv" if out_dir else default_out(name, runs)
    run_paper(name, {**kw, "out": runs}, designs=designs, columns=columns, seeds=seeds, out_csv=out_csv,
              method_options=parse_method_options(method_option), baselines=baselines, checkpoints=checkpoints,
              training=Training(train, train_steps, [Path(d) for d in train_data]), progress=not no_progress,
              metrics=wanted)
