"""User-facing errors become one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations


def user_errors() -> tuple[type[Exception], ...]:
    """The exception types that mean 'bad input': each message already names the fix."""
    from mctsep.config import ConfigError
    from mctsep.envs.base import EnvError

    found: list[type[Exception]] = [EnvError, ConfigError]
    from mctsep.parallel import ParallelError
    from mctsep.policy.base import PolicyError
    from mctsep.train.common import TrainError

    found += [PolicyError, TrainError, ParallelError]
    return tuple(found)
