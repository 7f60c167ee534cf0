"""Every error that means "bad input": one base class, so the CLI has one error path.

Each subclass names the layer that raised it; every message names the problem and the fix, so
the command line prints it as one line and exits 2 (``cli.app.main``).
"""

from __future__ import annotations


class UserError(Exception):
    """A problem with the user's input; the message names the fix."""


class EnvError(UserError):
    """A problem with the user's input (data path, split, game file): the message names the fix."""


class ConfigError(UserError):
    """A config file that does not parse or does not validate; the message names the key."""


class PolicyError(UserError):
    """A problem with the user's model set-up (path, adapter, config): one line naming the fix."""


class TrainError(UserError):
    """Bad training input (rows, adapter, model): one line naming the fix."""


class ParallelError(UserError):
    """Ray missing, or a worker that cannot start; the message names the cause and the fix."""
