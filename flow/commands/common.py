"""Options shared by several commands."""

from __future__ import annotations

import click

benchmarks_option = click.option(
    "--benchmarks",
    type=click.Path(file_okay=False),
    default=None,
    help="Folder searched for designs given by name (default: $FLOW_BENCHMARKS).",
)
threads_option = click.option(
    "--threads", type=click.IntRange(min=0), default=0, show_default=True,
    help="Placer threads (built-in kernels and DREAMPlace's num_threads) for seeds run in this process; "
         "0: $OMP_NUM_THREADS, else every core. A Dask worker runs 1. The placement is the same at every count.")


def split_list(text: str | None) -> list[str]:
    """A comma-separated option as its non-empty, stripped items (`"a, b,"` -> `["a", "b"]`)."""
    return [t.strip() for t in (text or "").split(",") if t.strip()]


def parse_method_options(pairs: tuple[str, ...]) -> dict:
    """KEY=VALUE pairs; a VALUE that reads as JSON (5, 0.1, true) is that value, else a string."""
    import json

    from flow.errors import FlowError

    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise FlowError(f"--method-option {pair!r}: expected KEY=VALUE")
        try:
            out[key.strip()] = json.loads(value)
        except ValueError:
            out[key.strip()] = value
    return out


method_option = click.option(
    "--method-option", "method_option", multiple=True, metavar="KEY=VALUE",
    help="A method option (repeatable), e.g. candidates=4 or guidance_steps=10 for macrodiff; JSON values.")


def table_metrics(text: str | None) -> tuple[str, ...]:
    """`--metrics hpwl,congestion` of flow table and flow paper: hpwl always first, the rest known to flow.tables."""
    from flow.tables import METRICS

    wanted = tuple(dict.fromkeys(["hpwl", *split_list(text)]))
    if set(wanted) - set(METRICS):
        raise click.BadParameter(f"unknown {sorted(set(wanted) - set(METRICS))} (known: {', '.join(METRICS)})",
                                 param_hint="--metrics")
    return wanted


metrics_option = click.option(
    "--metrics", "metrics", default="hpwl", show_default=True,
    help="Comma-separated: hpwl (always), congestion (RUDY top-10 % ACE, mean and std over the seeds).")
