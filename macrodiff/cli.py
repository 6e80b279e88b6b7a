"""The ``macrodiff`` command line: ``dataset build``, ``train``, ``sample``. Only parses and calls the library."""

from __future__ import annotations

from pathlib import Path

import click

from flow.errors import FlowError


class _Group(click.Group):
    """A group that turns FlowError into a one-line click error."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except FlowError as exc:
            raise click.ClickException(str(exc)) from None


def _threads(n: int | None) -> None:
    import torch

    if n:
        torch.set_num_threads(n)


@click.group(cls=_Group)
def main() -> None:
    """MacroDiff+: training data, training and physics-guided sampling of macro placements."""


@main.group(cls=_Group)
def dataset() -> None:
    """Training data (rewired variants with reference placements)."""


@dataset.command("build")
@click.option("--designs", required=True,
              help="Comma-separated design names or .aux paths (e.g. ibm01,ibm02), or 'synthetic' for generated "
                   "designs with their hidden legal reference.")
@click.option("--variants", default=8, show_default=True, help="Variants per design (variant 0 = the design).")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="Dataset folder.")
@click.option("--jobs", default=1, show_default=True, help="Parallel worker processes.")
@click.option("--reference", type=click.Choice(["auto", "placer", "clustered", "guided", "pl", "expert"]),
              default="auto", show_default=True,
              help="Reference placement of each variant (auto: the flow placer when available, else guided; "
                   "expert: the better of that and the macrodiff pipeline's best candidate with --ckpt).")
@click.option("--ckpt", default=None, type=click.Path(exists=True, dir_okay=False),
              help="Checkpoint the expert reference samples with.")
@click.option("--candidates", default=2, show_default=True, help="Model candidates per variant (expert).")
@click.option("--benchmarks", default=None, type=click.Path(file_okay=False), help="Default: $FLOW_BENCHMARKS.")
@click.option("--placer-params", default=None, help='PlacerParams overrides as JSON, e.g. \'{"max_iterations": 500}\'.')
def dataset_build(designs: str, variants: int, out: str, jobs: int, reference: str, ckpt: str | None,
                  candidates: int, benchmarks: str | None, placer_params: str | None) -> None:
    """Build (or resume) a dataset."""
    import json

    from macrodiff.dataset import build_dataset

    try:
        pp = json.loads(placer_params) if placer_params else None
    except json.JSONDecodeError as exc:
        raise click.BadParameter(f"not JSON: {exc}", param_hint="--placer-params") from None

    names = [d.strip() for d in designs.split(",") if d.strip()]
    expert = {"ckpt": ckpt, "candidates": candidates} if ckpt else None
    res = build_dataset(names, variants, Path(out), jobs=jobs, reference=reference, benchmarks=benchmarks,
                        placer_params=pp, expert=expert, log=click.echo)
    built = sum(not r.get("skipped") for r in res)
    click.echo(f"{len(res)} variants in {out} ({built} built, {len(res) - built} cached)")


@main.command("train")
@click.option("--data", required=True, multiple=True, type=click.Path(exists=True, file_okay=False),
              help="Dataset folder (repeat to train on several).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Checkpoint (resumed if present).")
@click.option("--steps", default=2000, show_default=True, help="Total optimizer steps.")
@click.option("--batch-size", default=4, show_default=True)
@click.option("--lr", default=1e-3, show_default=True)
@click.option("--max-minutes", default=None, type=float, help="Stop (and save) after this wall time.")
@click.option("--device", default=None, help="cpu | cuda (default: cuda when available).")
@click.option("--noise", type=click.Choice(["full", "cell", "net"]), default="full", show_default=True)
@click.option("--branches", type=click.Choice(["full", "gnn", "transformer"]), default="full", show_default=True)
@click.option("--threads", default=None, type=int, help="torch CPU threads.")
@click.option("--export", "export", default=None, type=click.Path(dir_okay=False),
              help="Also write a small fp16 inference checkpoint here.")
@click.option("--holdout", default=None,
              help="Design sampled every --eval-every steps (macro HPWL unguided and guided -> <out>.eval.csv).")
@click.option("--eval-every", default=500, show_default=True)
@click.option("--hidden", default=None, type=int, help="GNN width (new runs; default of ModelConfig).")
@click.option("--gnn-layers", default=None, type=int, help="GNN layers (new runs).")
@click.option("--base-width", default=None, type=int, help="U-Net base width (new runs).")
@click.option("--benchmarks", default=None, type=click.Path(file_okay=False))
def train_cmd(data, out, steps, batch_size, lr, max_minutes, device, noise, branches, threads, export, holdout,
              eval_every, hidden, gnn_layers, base_width, benchmarks) -> None:
    """Train the denoiser on a dataset (resumes from --out when it exists)."""
    _threads(threads)
    from macrodiff.checkpoint import export_checkpoint
    from macrodiff.model import ModelConfig
    from macrodiff.train import TrainConfig, train

    cfg = TrainConfig(steps=steps, batch_size=batch_size, lr=lr, max_minutes=max_minutes, holdout=holdout,
                      eval_every=eval_every, benchmarks=benchmarks)
    size = {k: v for k, v in (("hidden", hidden), ("gnn_layers", gnn_layers), ("base_width", base_width)) if v}
    res = train([Path(d) for d in data], Path(out), model_config=ModelConfig(noise=noise, branches=branches, **size),
                config=cfg, device=device, log=click.echo)
    click.echo(f"trained to step {res['step']} (loss {res['final_loss']:.4f}) in {res['elapsed_s']} s -> {out}")
    if export:
        export_checkpoint(Path(out), Path(export))
        click.echo(f"exported {export}")


@main.command("sample")
@click.argument("design")
@click.option("--ckpt", default=None, type=click.Path(dir_okay=False), help="Default: the shipped checkpoint.")
@click.option("--seed", default=0, show_default=True)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output .pl.")
@click.option("--gif", default=None, type=click.Path(dir_okay=False), help="GIF of the denoising path.")
@click.option("--guidance", type=click.Choice(["cells", "macro", "full", "overlap", "none"]), default="cells",
              show_default=True, help="cells: cell-aware (default); macro: scale-free macro-level; full: the paper's.")
@click.option("--no-model", is_flag=True, help="The guidance alone from uniform random centres (no checkpoint): "
              "what guidance-only does.")
@click.option("--guidance-steps", default=None, type=int,
              help="cells: placer iterations at each DDIM step before the last (default 0); other guidance: "
                   "Adam steps K per DDIM step (paper table or 100).")
@click.option("--guidance-lr", default=None, type=float, help="eta (default: paper table or 0.01).")
@click.option("--steps", default=20, show_default=True, help="DDIM steps.")
@click.option("--candidates", default=None, type=int,
              help="Samples drawn, the best by its legalized macro HPWL kept (default: the method's).")
@click.option("--device", default=None, help="cpu | cuda (default: cuda when available).")
@click.option("--benchmarks", default=None, type=click.Path(file_okay=False))
@click.option("--threads", default=None, type=int, help="torch CPU threads.")
def sample_cmd(design, ckpt, seed, out, gif, guidance, no_model, guidance_steps, guidance_lr, steps, candidates,
               device, benchmarks, threads) -> None:
    """Sample macro positions of DESIGN (name or .aux) and write a .pl (pads and cells as in the design):
    the same pipeline as the flow's macrodiff (or, with --no-model, guidance-only) method."""
    _threads(threads)
    from flow.bookshelf import write_pl
    from flow.bookshelf.locate import load_design
    from flow.metrics import hpwl, macro_hpwl
    from macrodiff.method import GuidanceOnlyMethod, MacroDiffMethod
    from macrodiff.sampler import macro_overlap_pct

    d = load_design(design, benchmarks)
    method = GuidanceOnlyMethod() if no_model else MacroDiffMethod()
    opts = {"ckpt": ckpt, "guidance": guidance, "guidance_steps": guidance_steps, "guidance_lr": guidance_lr,
            "steps": steps, "candidates": candidates, "gif": bool(gif)}
    work = Path(gif).parent if gif else Path(out).parent
    res = method.sample(d, seed=seed, device=device, work_dir=work,
                        options={k: v for k, v in opts.items() if v is not None})
    placed = res.placement
    write_pl(Path(out), d, placed)
    t = res.info["times"]
    click.echo(f"{d.name}: {res.info['macros']} macros, best of {len(res.info['candidates'])}, CPU "
               f"{res.info['cpu_seconds']:.1f}s (last model {t.get('model_s', 0):.1f}s, guidance "
               f"{t.get('guidance_s', 0):.1f}s); HPWL {hpwl(d, placed):.4g}, macro HPWL {macro_hpwl(d, placed):.4g}, "
               f"macro overlap {macro_overlap_pct(d, placed):.2f}% of core -> {out}")
    if gif:
        Path(res.info["gif"]).replace(gif)
        click.echo(f"GIF -> {gif}")


def _check_baselines(folder: str | None) -> None:
    """--baselines is the folder that holds chipdiffusion-iccad04/ (flow paper's); the files' own folder is refused."""
    if folder and not (Path(folder) / "chipdiffusion-iccad04").is_dir() and any(Path(folder).glob("*.macros.pl")):
        raise click.BadParameter(f"{folder} holds the .macros.pl files themselves: give the folder that holds them "
                                 "as chipdiffusion-iccad04/ (as flow paper --baselines)", param_hint="--baselines")


@main.command("bench")
@click.option("--designs", required=True, help="Comma-separated designs (e.g. ibm01,ibm02,ibm03,ibm04,ibm06).")
@click.option("--seeds", default=5, show_default=True, help="Seeds per column (mixed: --mixed-seeds).")
@click.option("--mixed-seeds", default=1, show_default=True, help="Seeds of the mixed-size column (slow).")
@click.option("--columns", default=None,
              help="Comma-separated subset of unguided,macro-guidance-only,macrodiff,macrodiff-paper,"
                   "guidance-only,initial,chipdiffusion,mixed, and macrodiff-congestion (macrodiff with "
                   "congestion_rounds=3: only when named; default: all the others).")
@click.option("--runs", default="runs/bench", show_default=True, type=click.Path(file_okay=False),
              help="Runs folder of the flow columns (resumable).")
@click.option("--out", "out", default="runs/bench/macrodiff_bench.csv", show_default=True,
              type=click.Path(dir_okay=False), help="Summary CSV (.seeds.csv and .md beside it).")
@click.option("--placer", type=click.Choice(["auto", "dreamplace", "builtin"]), default="builtin", show_default=True)
@click.option("--jobs", default=1, show_default=True, help="Parallel seed processes.")
@click.option("--baselines", default=None, type=click.Path(file_okay=False),
              help="Folder holding chipdiffusion-iccad04/<design>.macros.pl, as flow paper's (default "
                   "$FLOW_BASELINES, else baselines/ beside the benchmarks).")
@click.option("--ckpt", default=None, type=click.Path(dir_okay=False), help="Default: the shipped checkpoint.")
@click.option("--device", default=None, help="cpu | cuda (default: cuda when available).")
@click.option("--benchmarks", default=None, type=click.Path(file_okay=False))
@click.option("--force", is_flag=True, help="Rerun the finished flow seeds too (as flow table --force).")
def bench_cmd(designs, seeds, mixed_seeds, columns, runs, out, placer, jobs, baselines, ckpt, device,
              benchmarks, force) -> None:
    """Macro-level HPWL and overlap of every sample kind, and final HPWL after the flow, per design.

    The flow columns are the preset macrodiff-bench run through the flow's grid planner: a seed with a
    finished metrics.json (same placer) is read back, not run again (--force reruns it)."""
    from macrodiff.bench import DEFAULT_COLUMNS, DIRECT_COLUMNS, FLOW_COLUMNS, BenchConfig, run_bench

    cols = [c.strip() for c in columns.split(",")] if columns else list(DEFAULT_COLUMNS)
    bad = set(cols) - {*DIRECT_COLUMNS, *FLOW_COLUMNS}
    if bad:
        raise click.BadParameter(f"unknown columns {sorted(bad)}", param_hint="--columns")
    _check_baselines(baselines)
    cfg = BenchConfig(designs=[d.strip() for d in designs.split(",") if d.strip()], seeds=seeds, runs=Path(runs),
                      placer=placer, jobs=jobs, mixed_seeds=mixed_seeds,
                      baselines=Path(baselines) if baselines else None, benchmarks=benchmarks, device=device,
                      ckpt=ckpt, columns=cols, force=force)
    run_bench(cfg, Path(out), log=click.echo)
