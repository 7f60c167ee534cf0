"""Names on the command line -> task sources and environments, in one place."""

from __future__ import annotations

from pathlib import Path

from mctsep.envs.base import EnvError, TaskSource

ENV_NAMES = ("alfworld", "generated")


def task_source(env: str, data_path: str | Path | None = None) -> TaskSource:
    """``alfworld``: the real games under ALFWORLD_DATA; ``generated``: the embedded games."""
    if env == "alfworld":
        from mctsep.envs.alfworld import AlfworldTasks

        return AlfworldTasks(data_path)
    if env == "generated":
        from mctsep.envs.generated import GeneratedTasks

        return GeneratedTasks()
    raise EnvError(f"unknown environment '{env}': choose one of {', '.join(ENV_NAMES)}")


def make_env(env: str, max_steps: int = 50):
    """Both sources play on the real ALFWorld engine (generated games are ALFWorld games)."""
    if env not in ENV_NAMES:
        raise EnvError(f"unknown environment '{env}': choose one of {', '.join(ENV_NAMES)}")
    from mctsep.envs.alfworld import AlfworldEnv

    return AlfworldEnv(max_steps=max_steps)
