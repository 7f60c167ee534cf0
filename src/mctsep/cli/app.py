"""The typer application and the one error boundary around it.

Exit codes: 0 all is well; 1 a check found a failure (``verify``, ``envs expert``); 2 bad input
of any kind (a usage error, a config that does not validate, a path that cannot be read or
written, a file that does not parse), printed as one line on stderr; 130 interrupted.
"""

from __future__ import annotations

import mctsep.core.offline  # noqa: F401  (first: hub libraries offline before anything imports them)

# isort: split

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import click
import typer
from rich.console import Console

from mctsep.cli import (
    archive_cmd,
    audit_cmd,
    branch_cmd,
    compare_cmd,
    config_cmd,
    data_cmd,
    envs_cmd,
    eval_cmd,
    report_cmd,
    run_cmd,
    search_cmd,
)
from mctsep.cli.errors import click_exceptions, one_line, user_errors

app = typer.Typer(
    name="mctsep",
    help="Train LLM agents with MCTS-guided online preference optimisation (MCTS-EP).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    # Docstrings wrap at ~100 columns; markdown reflows each paragraph to the terminal's width
    # (rich mode keeps every source line break, which at 80 columns leaves ragged half lines).
    rich_markup_mode="markdown",
)
app.add_typer(envs_cmd.app, name="envs")
app.add_typer(data_cmd.app, name="data")
app.add_typer(archive_cmd.app, name="archive")
app.command("demo")(run_cmd.demo)
app.command("run")(run_cmd.run)
app.command("search")(search_cmd.search)
app.command("verify")(search_cmd.verify)
app.command("eval")(eval_cmd.evaluate)
app.command("report")(report_cmd.report)
app.command("audit")(audit_cmd.audit)
app.command("compare")(compare_cmd.compare)
app.command("branch")(branch_cmd.branch)
app.command("config")(config_cmd.config)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the command is, as Ctrl-C is."""


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM (``kill``, ``timeout``, a scheduler) unwinds the command as Ctrl-C does, so every
    ``finally`` runs: a stopped run records the wall time of the stage it was in and releases its
    folder. It matters most for a run started in the background by a script (``nohup ... &``),
    which inherits SIGINT ignored and so can only be stopped by SIGTERM. The previous handler
    comes back afterwards (``main`` is also called in-process, by tests)."""
    def raise_terminated(_signum: int, _frame: object) -> None:
        raise Terminated

    try:
        before = signal.signal(signal.SIGTERM, raise_terminated)
    except ValueError:  # not the main thread: signals cannot be handled here
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the command, map every way it can end onto an exit code."""
    err = Console(stderr=True, soft_wrap=True)
    # typer ships its own copy of click: catch the exception classes of both.
    kinds = click_exceptions()
    try:
        with terminate_as_interrupt():
            code = app(args=argv, standalone_mode=False)
    except kinds.no_args as exc:  # bare `mctsep` or `mctsep envs`: the help, as click does
        click.echo(exc.ctx.get_help() if exc.ctx else "see mctsep --help", err=True)
        return 2
    except kinds.usage as exc:
        command = exc.ctx.command_path if exc.ctx else "mctsep"
        err.print(f"[bold red]error:[/] {command}: {one_line(exc.format_message())} "
                  f"(see {command} --help)", highlight=False)
        return 2
    except kinds.exit as exc:
        return exc.exit_code
    except kinds.abort:
        err.print("aborted")
        return 130
    except Terminated:
        err.print("terminated")
        return 143
    except KeyboardInterrupt:
        err.print("interrupted")
        return 130
    except kinds.click as exc:
        err.print(f"[bold red]error:[/] {one_line(exc.format_message())}", highlight=False)
        return exc.exit_code or 2
    except user_errors() as exc:
        err.print(f"[bold red]error:[/] {one_line(str(exc))}", highlight=False)
        return 2
    # standalone_mode=False: click returns typer.Exit's code instead of raising it
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
