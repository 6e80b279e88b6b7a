"""The `flow` command line. Subcommands are imported lazily so that `flow --help` and `flow info`
start without importing torch; each lives in its own module under `flow/commands/`.
"""

from __future__ import annotations

import importlib
import logging
import sys

import click

# name -> "module:attribute"; a module is imported only when its command runs
COMMANDS = {
    "info": "flow.commands.info:info",
    "convert": "flow.commands.convert:convert",
    "fetch": "flow.commands.fetch:fetch",
    "eval": "flow.commands.evaluate:eval_cmd",
    "plot": "flow.commands.plot:plot",
    "generate": "flow.commands.generate:generate",
    "place": "flow.commands.place:place",
    "legalize-macros": "flow.commands.legalize:legalize_macros",
    "run": "flow.commands.run:run",
    "methods": "flow.commands.run:methods",
    "table": "flow.commands.table:table",
    "paper": "flow.commands.paper:paper",
    "report": "flow.commands.report:report",
    "bench": "flow.commands.bench:bench",
    "demo": "flow.commands.demo:demo",
    "doctor": "flow.commands.doctor:doctor",
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        target = COMMANDS.get(name)
        if target is None:
            return None
        module, attr = target.split(":")
        return getattr(importlib.import_module(module), attr)


@click.group(cls=LazyGroup)
@click.option("-v", "--verbose", count=True, help="More log output (-vv for debug).")
def cli(verbose: int) -> None:
    """macrodiff-flow: place macros, place cells, evaluate exactly."""
    level = logging.WARNING - 10 * min(verbose, 2)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def main() -> None:
    """Console entry point: FlowError becomes a one-line message and exit code 1."""
    from flow.errors import FlowError

    try:
        rc = cli.main(standalone_mode=False)  # a command's click Exit(code) comes back as its code
        if isinstance(rc, int) and rc:
            sys.exit(rc)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except FlowError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
