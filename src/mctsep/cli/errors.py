"""User-facing errors become one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import types
from dataclasses import dataclass


def user_errors() -> tuple[type[BaseException], ...]:
    """The exception types that mean 'bad input'.

    UserError messages already name the fix. OSError is a path the user gave that cannot be
    read or written (its message names the path); pydantic's ValidationError is a config value
    that reached a model without passing through ``config.loading`` (which names the key).
    """
    from pydantic import ValidationError

    from mctsep.core.errors import UserError

    return (UserError, OSError, ValidationError)


def one_line(message: str) -> str:
    """A message on one line: usage errors and validation errors can span several."""
    return " ".join(part.strip() for part in message.strip().splitlines() if part.strip())


@dataclass(frozen=True)
class ClickExceptions:
    no_args: tuple[type[BaseException], ...]
    usage: tuple[type[BaseException], ...]
    exit: tuple[type[BaseException], ...]
    abort: tuple[type[BaseException], ...]
    click: tuple[type[BaseException], ...]


def click_exceptions() -> ClickExceptions:
    """click's exception classes, from click itself and from the copy of it typer ships
    (typer >= 0.20 raises ``typer._click.exceptions.*``, which ``click.exceptions`` misses)."""
    import click.exceptions

    modules: list[types.ModuleType] = [click.exceptions]
    try:
        import typer._click.exceptions as vendored

        modules.append(vendored)
    except ImportError:  # an older typer that uses click itself
        pass

    def each(name: str) -> tuple[type[BaseException], ...]:
        return tuple(getattr(m, name) for m in modules if hasattr(m, name))

    return ClickExceptions(
        no_args=each("NoArgsIsHelpError"),
        usage=each("UsageError"),
        exit=each("Exit"),
        abort=each("Abort"),
        click=each("ClickException"),
    )
