"""The ``mctsep`` command: ``demo | envs | data`` (and, as they land, search, train, run, eval)."""

from mctsep.cli.app import app, main

__all__ = ["app", "main"]
