"""`flow place DESIGN --out OUT.pl`: place the std cells (and with --mixed the macros) with the
built-in analytical placer, or with DREAMPlace (`--placer dreamplace`, when installed) on the same input."""

from __future__ import annotations

import json
from dataclasses import fields

import click

from flow.commands.common import benchmarks_option, threads_option


def _parse_params(items: tuple[str, ...]) -> dict:
    from flow.errors import FlowError
    from flow.placer import PlacerParams

    types = {f.name: f.type for f in fields(PlacerParams)}
    out: dict = {}
    for item in items:
        if "=" not in item:
            raise FlowError(f"--param {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        if k not in types:
            raise FlowError(f"--param {k!r}: unknown placer parameter (known: {', '.join(sorted(types))})")
        t = str(types[k])
        try:
            if "bool" in t:
                out[k] = v.lower() in ("1", "true", "yes", "on")
            elif "int" in t:
                out[k] = int(v)
            elif "float" in t:
                out[k] = float(v)
            else:
                out[k] = v
        except ValueError as exc:
            raise FlowError(f"--param {k}={v!r}: {exc}") from exc
    return out


@click.command()
@click.argument("design")
@click.option("--fixed-macros", "fixed_macros", type=click.Path(exists=True, dir_okay=False), default=None,
              help="A .pl whose macro positions are taken and kept fixed (pads come from the design).")
@click.option("--mixed", is_flag=True, help="Mixed-size mode, one run: movable macros and cells in one global "
              "placement, the macros legalized, then the cells legalized and detail-placed around them.")
@click.option("--placer", type=click.Choice(["builtin", "dreamplace"]), default="builtin", show_default=True,
              help="dreamplace: the same input through the flow's DREAMPlace adapter (its own log beside OUT).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="The .pl to write.")
@click.option("--device", type=click.Choice(["cpu", "cuda"]), default=None, help="Default: CUDA when available.")
@click.option("--log", "log_file", type=click.Path(dir_okay=False), default=None,
              help="Log with HPWL/overflow per iteration and the time of each phase.")
@click.option("--param", "param", multiple=True, help="Placer parameter KEY=VALUE (see PlacerParams).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@click.option("--quiet", is_flag=True, help="No progress bars.")
@click.option("--timeout", type=float, default=3600.0, show_default=True,
              help="--placer dreamplace: seconds before its run is stopped (a failure).")
@threads_option
@benchmarks_option
def place(design: str, fixed_macros: str | None, mixed: bool, placer: str, seed: int, out: str, device: str | None,
          log_file: str | None, param: tuple[str, ...], as_json: bool, quiet: bool, timeout: float,
          threads: int, benchmarks: str | None) -> None:
    """Place DESIGN's std cells around its macros (or everything with --mixed) and write OUT.pl."""
    from pathlib import Path

    from flow.bookshelf import read_placement, write_pl
    from flow.bookshelf.locate import load_design
    from flow.errors import FlowError
    from flow.placer import PlacerParams
    from flow.placer import place as run
    from flow.placer.threads import placer_threads

    if fixed_macros and mixed:
        raise FlowError("--fixed-macros and --mixed exclude each other")
    params = PlacerParams.from_dict(_parse_params(param))
    d = load_design(design, benchmarks)
    placement = d.placement.copy()
    macros = d.macro_mask
    if fixed_macros:
        given = read_placement(Path(fixed_macros), d, require_all=False)
        placement.x[macros], placement.y[macros] = given.x[macros], given.y[macros]
        placement.orient[macros] = given.orient[macros]
        placement.fixed_flag[macros] = True
    elif not mixed:
        placement.fixed_flag[macros] = True
    with placer_threads(threads) as n:
        if placer == "dreamplace":
            res = _run_dreamplace(d, placement, mixed=mixed, seed=seed, device=device, out=Path(out), params=param,
                                  timeout=timeout)
        else:
            res = run(d, placement, mixed=mixed, seed=seed, device=device, params=params,
                      log_path=Path(log_file) if log_file else None, progress=not quiet)
    if not res.legal:
        from flow.metrics.legality import check_legality

        bad = {k: v for k, v in check_legality(d, res.placement).to_dict()["violations"].items() if v}
        raise FlowError(f"{d.name}: the placement is not legal ({bad}; fixed objects that overlap make any "
                        f"placement illegal: try --mixed or --fixed-macros); nothing written")
    write_pl(Path(out), d.with_placement(res.placement), res.placement)
    info = {"design": d.name, "hpwl": res.hpwl, "legal": res.legal, "iterations": res.iterations,
            "threads": n, "times": {k: round(v, 3) for k, v in res.times.items()}, "out": str(out)}
    if as_json:
        click.echo(json.dumps(info, indent=2))
    else:
        t = res.times.get("total", 0.0)
        how = "DREAMPlace" if placer == "dreamplace" else f"{res.iterations} GP iterations"
        click.echo(f"{d.name}: HPWL {res.hpwl:.6g}, legal {res.legal}, {how}, {t:.1f} s -> {out}")


def _run_dreamplace(design, placement, *, mixed: bool, seed: int, device: str | None, out, params: tuple[str, ...],
                    timeout: float = 3600.0):
    """DREAMPlace through the flow's adapter (work folder beside OUT), as a result with the built-in
    placer's fields (placement, hpwl, legal, iterations, times)."""
    import time
    from types import SimpleNamespace

    from flow.errors import FlowError
    from flow.metrics import hpwl
    from flow.metrics.legality import check_legality
    from flow.stages.placers import place_cells, place_mixed, resolve_placer

    if params:
        raise FlowError("--param sets the built-in placer's parameters; DREAMPlace takes its own defaults here")
    resolve_placer("dreamplace")  # a clear error when it is not installed
    t0 = time.perf_counter()
    placed, _, info = (place_mixed if mixed else place_cells)(
        design, placement, placer="dreamplace", seed=seed, device=device or "cpu",
        work_dir=out.parent / f"{out.stem}.dreamplace", placer_params={}, timeout=timeout)
    legal = check_legality(design, placed).legal
    return SimpleNamespace(placement=placed, hpwl=hpwl(design, placed), legal=bool(legal), iterations=0,
                           times={"total": time.perf_counter() - t0, "dreamplace": info.get("dreamplace_seconds", 0.0)})
