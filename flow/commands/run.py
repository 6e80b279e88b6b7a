"""`flow run DESIGN --method M --seeds N ...` and `flow methods`."""

from __future__ import annotations

import json
import os
from pathlib import Path

import click
import numpy as np

from flow.commands.common import benchmarks_option, method_option, parse_method_options, threads_option


def _placer_params(text: str | None) -> dict:
    """--placer-params: a JSON object, or the path of a JSON file; default $FLOW_PLACER_PARAMS."""
    from flow.errors import FlowError

    text = text if text is not None else os.environ.get("FLOW_PLACER_PARAMS")
    if not text:
        return {}
    src = "--placer-params"
    if not text.lstrip().startswith("{"):
        path = Path(text)
        if not path.is_file():
            raise FlowError(f"--placer-params: {text!r} is neither a JSON object nor a file")
        text, src = path.read_text(), str(path)
    try:
        obj = json.loads(text)
    except ValueError as exc:
        raise FlowError(f"{src}: not valid JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise FlowError(f"{src}: expected a JSON object")
    return obj


def run_options(f=None, *, with_out: bool = True):
    """The options shared by `flow run` and `flow table` (`flow table` has its own --out)."""
    if f is None:
        return lambda g: run_options(g, with_out=with_out)
    opts = [
        click.option("--seeds", type=click.IntRange(min=1), default=1, show_default=True, help="Number of seeds."),
        click.option("--seed-base", type=click.IntRange(min=0), default=0, show_default=True,
                     help="First seed (>= 0)."),
        click.option("--placer", type=click.Choice(["auto", "dreamplace", "builtin"]), default="auto",
                     show_default=True, help="Cell placer (auto: DREAMPlace when installed, else built-in)."),
        click.option("--device", type=click.Choice(["cpu", "cuda"]), default=None,
                     help="Default: cuda when available, else cpu."),
        click.option("--force", is_flag=True, help="Redo every stage even if its outputs are up to date."),
        click.option("--coords", type=click.Choice(["centre", "center", "lower-left"]), default=None,
                     help="pl:PATH coordinates (default: detected)."),
        click.option("--pads", type=click.Choice(["fixed", "as-given"]), default=None,
                     help="pl:PATH pad rule (default fixed: pads stay where the design has them)."),
        click.option("--ckpt", type=str, default=None, help="Checkpoint for model-based methods (macrodiff)."),
        click.option("--placer-params", type=str, default=None,
                     help="Placer parameters: JSON object or JSON file (default $FLOW_PLACER_PARAMS)."),
        click.option("--timeout", type=float, default=3600.0, show_default=True, help="External placer timeout (s)."),
        click.option("--no-plots", is_flag=True, help="Do not draw a picture per stage."),
        click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
                     help="Seeds in parallel: N > 1 starts a Dask LocalCluster of N single-thread worker processes."),
        click.option("--scheduler", type=str, default=None, metavar="ADDRESS",
                     help="Run the seeds on an existing Dask cluster: its scheduler address (tcp://host:8786) or "
                          "scheduler file (*.json); its workers must see the same files (README: The grid on Dask)."),
        click.option("--as-given", is_flag=True,
                     help="Place an original-format ISPD2005 design as it is (default: its MMS form, as the paper)."),
        click.option("--mms-dir", type=click.Path(file_okay=False), default=None,
                     help="Real MMS files (<name>.aux, or <name>.nodes for the macro set) used instead of the "
                          "flow's own MMS conversion of an original-format ISPD2005 design."),
        threads_option,
        benchmarks_option,
    ]
    if with_out:
        opts.insert(4, click.option("--out", "out", type=click.Path(file_okay=False), default="runs",
                                    show_default=True, help="Runs folder (runs/<design>/<method>/seed<k>/)."))
    for o in reversed(opts):
        f = o(f)
    return f


def make_config(method: str, kw: dict):
    from flow.stages.runner import RunConfig

    return RunConfig(
        method=method, seeds=kw["seeds"], seed_base=kw["seed_base"], placer=kw["placer"], device=kw["device"],
        out=Path(kw["out"]), force=kw["force"], coords=kw["coords"], pads=kw["pads"], ckpt=kw["ckpt"],
        placer_params=_placer_params(kw["placer_params"]), plots=not kw["no_plots"], benchmarks=kw["benchmarks"],
        timeout=kw["timeout"], options=parse_method_options(tuple(kw.get("method_option") or ())),
        threads=kw.get("threads", 0),
    )


def placed_design(design: str, kw: dict, methods: list[str]) -> str:
    """The design the runner gets: the MMS form of an original-format ISPD2005 design (made once, cached
    under the runs folder), else the design as named; what was chosen, and why, goes to stderr."""
    from flow.bookshelf.locate import find_aux
    from flow.generate.marker import oracle_note
    from flow.ispd2005.select import placed_form

    choice = placed_form(find_aux(design, kw["benchmarks"]), Path(kw["out"]), kw["as_given"], kw["mms_dir"])
    if choice.design is not None and kw.get("jobs", 1) == 1 and not kw.get("scheduler"):  # seeds run here
        from flow.stages.runner import keep_loaded

        keep_loaded(design, kw["benchmarks"], choice.aux, choice.design)  # the check's read, not a second one
    for line in choice.lines:
        click.echo(line, err=True)
    for w in choice.warnings:
        click.echo(f"warning: {w}", err=True)
    if "initial" in methods:
        note = oracle_note(choice.aux.parent, choice.aux.stem)
        if note:
            click.echo(f"warning: method initial on {note}", err=True)
    return str(choice.aux.resolve()) if choice.form.startswith("mms") else design


def _fmt(v, spec: str = ".6g") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    return format(v, spec) if isinstance(v, int | float) else str(v)


@click.command()
@click.argument("design")
@click.option("--method", "-m", default="macrodiff", show_default=True,
              help="Method name (see `flow methods`) or pl:PATH; the default is the product's method, MacroDiff+.")
@run_options
@method_option
@click.option("--quiet", "-q", is_flag=True, help="Only the summary.")
def run(design: str, method: str, quiet: bool, **kw) -> None:
    """Run sample -> legalize -> place -> finalize -> evaluate per seed (resumable).

    The method defaults to macrodiff (MacroDiff+ with cell-aware guidance). An original-format ISPD2005
    design is placed in its MMS form (converted once, cached in <out>/_mms/) unless --as-given."""
    from flow.stages.dispatch import run_tasks
    from flow.stages.runner import resolve

    cfg = resolve(make_config(method, kw))
    design = placed_design(design, kw, [method])
    click.echo(f"placer: {cfg.placer} ({cfg.placer_reason}); device: {cfg.device}")
    echo = None if quiet else (lambda s: click.echo(s, err=True))
    results = run_tasks([(design, cfg, s) for s in cfg.seed_list()], jobs=kw["jobs"], echo=echo,
                        scheduler=kw["scheduler"])
    click.echo(f"{'seed':>5} {'status':7} {'hpwl':>14} {'legal':6} {'macro_disp':>12} {'seconds':>8}  folder")
    for r in results:
        m = r.metrics
        click.echo(f"{r.seed:>5} {r.status:7} {_fmt(m.get('hpwl')):>14} {_fmt(m.get('legal')):6} "
                   f"{_fmt(m.get('macro_displacement_total')):>12} {_fmt(m.get('total_seconds'), '.1f'):>8}  "
                   f"{r.folder}")
        if r.status != "ok":
            click.echo(f"      reason: {r.reason}")
    if results:
        notes = oracle_notes([design], [method], kw["benchmarks"])
        click.echo(f"wrote {write_run_table(results, cfg.seed_list(), notes)} (mean / std / best over the seeds)")
    failed = [r for r in results if r.status != "ok"]
    if failed:
        raise click.ClickException(f"{len(failed)} of {len(results)} seeds failed")


def oracle_notes(designs: list[str], methods: list[str], benchmarks: str | None) -> list[str]:
    """Lines a table.md must carry: `initial` is an oracle on a `generate --like` design."""
    from flow.bookshelf.locate import find_aux
    from flow.generate.marker import oracle_note

    if "initial" not in methods:
        return []
    notes = []
    for d in designs:
        aux = find_aux(d, benchmarks)
        note = oracle_note(aux.parent, aux.stem)
        if note:
            notes.append(f"`initial` on {note}")
    return notes


def write_run_table(results: list, seeds: list[int], notes: list[str]) -> Path:
    """table.csv / .seeds.csv / .md / .tex of one design and method beside its seed folders."""
    from flow.tables import table_of_runs

    method_dir = Path(results[0].folder).parent
    design_dir = method_dir.parent
    _, _, paths = table_of_runs(design_dir.parent, [design_dir.name], [method_dir.name], seeds,
                                method_dir / "table.csv", notes)
    return paths["csv"]


@click.command()
def methods() -> None:
    """List the macro-placement methods."""
    from flow.methods.registry import list_methods

    rows = list_methods()
    width = max(len(n) for n, _ in rows)
    for name, desc in rows:
        click.echo(f"{name:{width}s}  {desc}")
