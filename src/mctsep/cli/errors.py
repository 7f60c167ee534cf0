"""User-facing errors become one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations


def user_errors() -> tuple[type[Exception], ...]:
    """The exception types that mean 'bad input': each message already names the fix."""
    from mctsep.core.errors import UserError

    return (UserError,)
