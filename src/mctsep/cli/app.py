"""The typer application and the error boundary around it."""

from __future__ import annotations

import sys

import click
import typer
from rich.console import Console

from mctsep.cli import (
    audit_cmd,
    config_cmd,
    data_cmd,
    envs_cmd,
    eval_cmd,
    report_cmd,
    run_cmd,
    search_cmd,
)
from mctsep.cli.errors import user_errors

app = typer.Typer(
    name="mctsep",
    help="Train LLM agents with MCTS-guided online preference optimisation (MCTS-EP).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.add_typer(envs_cmd.app, name="envs")
app.add_typer(data_cmd.app, name="data")
app.command("demo")(run_cmd.demo)
app.command("run")(run_cmd.run)
app.command("search")(search_cmd.search)
app.command("verify")(search_cmd.verify)
app.command("eval")(eval_cmd.evaluate)
app.command("report")(report_cmd.report)
app.command("audit")(audit_cmd.audit)
app.command("config")(config_cmd.config)


def main(argv: list[str] | None = None) -> int:
    """Entry point: user errors print one line naming the problem and exit 2."""
    err = Console(stderr=True)
    try:
        app(args=argv, standalone_mode=False)
    except user_errors() as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        return 2
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort:
        err.print("aborted")
        return 130
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
