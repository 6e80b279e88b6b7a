"""`flow generate`: a generated mixed-size design with a hidden legal reference placement."""

from __future__ import annotations

import click


@click.command()
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Folder for the design.")
@click.option("--cells", default=2000, show_default=True, type=click.IntRange(min=0), help="Std cells.")
@click.option("--macros", default=10, show_default=True, type=click.IntRange(min=0), help="Movable macros.")
@click.option("--pads", default=40, show_default=True, type=click.IntRange(min=0), help="Fixed I/O pads.")
@click.option("--utilization", default=0.7, show_default=True, type=float, help="Movable area / core area.")
@click.option("--like", default=None,
              help="Keep this real design's nodes, rows and fixed objects (an .aux path or a name).")
@click.option("--shuffle-macros", is_flag=True,
              help="With --like: draw the nets around NEW legal positions of the design's fixed in-core macros "
                   "(the .pl keeps the real ones), so the nets do not encode the macro answer.")
@click.option("--nets", type=click.IntRange(min=0), default=None, help="Number of nets (default: ~1.05 per node).")
@click.option("--pins", type=click.IntRange(min=0), default=None, help="Number of pins (default: 4 per net).")
@click.option("--max-degree", type=click.IntRange(min=2), default=None, help="Largest net degree.")
@click.option("--name", default=None, help="Design name (default: gen, or <like>_like).")
@click.option("--seed", default=0, show_default=True, type=int, help="Random seed (same seed, same design).")
@click.option("--benchmarks", type=click.Path(file_okay=False), default=None,
              help="Folder searched for --like given by name (default: $FLOW_BENCHMARKS).")
def generate(out_dir, cells, macros, pads, utilization, like, shuffle_macros, nets, pins, max_degree, name, seed,
             benchmarks) -> None:
    """Write a generated Bookshelf design plus <name>.ref.pl / <name>.ref.json (the hidden legal
    reference placement and its HPWL); prints the .aux path and the reference HPWL.

    With --like on a design whose macros are fixed (original-format ISPD2005), the nets are drawn around
    the macros' own positions, so `initial` is an oracle there; --shuffle-macros avoids that."""
    from flow.errors import FlowError
    from flow.generate import generate_to

    params: dict = {"seed": seed, "nets": nets, "pins": pins, "max_degree": max_degree}
    if shuffle_macros and like is None:
        raise FlowError("--shuffle-macros needs --like")
    if like is not None:
        params["shuffle_macros"] = shuffle_macros
        from flow.bookshelf.locate import find_aux

        params["like"] = find_aux(like, benchmarks)
    else:
        params.update(cells=cells, macros=macros, pads=pads, utilization=utilization)
    if name is not None:
        params["name"] = name
    aux, info = generate_to(out_dir, **params)
    click.echo(f"design        {aux}")
    click.echo(f"reference     {aux.with_name(info['reference_pl'])}")
    click.echo(f"reference HPWL {info['hpwl']:.6g}")
    secs = info["params"]["generate_seconds"]
    click.echo(f"nodes {info['nodes']}  nets {info['nets']}  pins {info['pins']}  ({secs} s)")
    _say_oracle(info)


def _say_oracle(info: dict) -> None:
    """Whether `initial` (the design's .pl) is an oracle on the design just written."""
    from flow.generate.marker import ORACLE_NOTE

    gp = info.get("params") or {}
    if info.get("initial_is_oracle"):
        click.echo(f"note: {ORACLE_NOTE}", err=True)
    elif gp.get("shuffle_macros"):
        click.echo("macros: the nets were drawn around new legal positions of the fixed in-core macros; the .pl "
                   "keeps the real design's positions, so `initial` is a fair baseline (the reference .ref.pl has "
                   "the new ones)", err=True)
