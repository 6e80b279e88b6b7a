"""`flow demo`: the main job on an embedded default design the project generates itself."""

from __future__ import annotations

from pathlib import Path

import click

from flow.commands.common import split_list

DEFAULT_METHODS = "macrodiff,macrodiff-paper,dreamplace-mixed,initial,random"


@click.command()
@click.option("--out", "out", type=click.Path(file_okay=False), default="runs/demo", show_default=True,
              help="Folder for the generated design, the runs and the table.")
@click.option("--cells", type=int, default=3000, show_default=True, help="Std cells of the generated design.")
@click.option("--macros", type=int, default=16, show_default=True, help="Movable macros.")
@click.option("--pads", type=int, default=64, show_default=True, help="Fixed I/O pads on the boundary.")
@click.option("--seed", type=int, default=1, show_default=True, help="Generator seed.")
@click.option("--methods", default=DEFAULT_METHODS, show_default=True, help="Comma-separated methods.")
@click.option("--seeds", type=click.IntRange(min=1), default=2, show_default=True, help="Seeds per method.")
@click.option("--device", type=click.Choice(["cpu", "cuda"]), default=None, help="Default: cuda when available.")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True, help="Seeds in parallel.")
def demo(out: str, cells: int, macros: int, pads: int, seed: int, methods: str, seeds: int, device: str | None,
         jobs: int) -> None:
    """Generate a mixed-size design, run every method through the whole flow, write a table.

    Steps: `flow generate` (a design with a hidden legal reference placement), then `flow table`
    over the methods (sample -> legalize -> place -> finalize -> evaluate per seed), then the
    table (CSV, Markdown, LaTeX), a picture per stage under OUT/runs and the HTML report
    OUT/report.html (`flow report`).
    """
    from flow.commands.run import make_config
    from flow.generate import generate_to
    from flow.tables import build_table

    root = Path(out)
    design_dir = root / "design"
    aux = design_dir / "demo.aux"
    if aux.exists():
        click.echo(f"design: {aux} (already generated)")
    else:
        aux, info = generate_to(design_dir, cells=cells, macros=macros, pads=pads, seed=seed, name="demo")
        click.echo(f"design: {aux} (reference HPWL {info['hpwl']:.6g})")
    kw = dict(seeds=seeds, seed_base=0, placer="auto", device=device, out=str(root / "runs"), force=False,
              coords=None, pads=None, ckpt=None, placer_params=None, no_plots=False, benchmarks=None,
              timeout=3600.0)
    cfg = make_config("initial", kw)
    names = split_list(methods)
    summary, _, ran, paths = build_table([str(aux)], names, cfg, root / "table.csv", jobs=jobs, progress=True,
                                         metrics=("hpwl", "congestion"))
    failed = [r for r in ran if r.status != "ok"]
    click.echo(paths["md"].read_text())
    click.echo(f"wrote {', '.join(str(p) for p in paths.values())}; per-seed folders under {root / 'runs'}")
    if ran and not failed:
        from flow.report.build import build_report

        rep = build_report(root, root / "report.html", hints=[design_dir])
        click.echo(f"report: {rep.path} (open it in a browser; pictures embedded)")
    if failed:
        for r in failed:
            click.echo(f"  failed: {r.method} seed{r.seed}: {r.reason}", err=True)
        raise click.ClickException(f"{len(failed)} seeds failed")
