"""The options every command shares: ``--config FILE``, ``--preset NAME``, ``--set key=value``
(and ``--mode`` of the commands that build an environment).

One config tree (``mctsep.config``) is the source of every default. A command starts from a
config file or a preset, applies its everyday flags (``--env``, ``--model``, ...), then every
``--set key.path=value`` in order, and validates the result as a whole.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from mctsep.config import RunConfig, apply_overrides, load_yaml, run_preset
from mctsep.core.errors import ConfigError

CONFIG = typer.Option(
    None, "--config", help="A RunConfig YAML (configs/*.yaml, a run's config.yaml)."
)
MODE = typer.Option(
    None, "--mode", help="How the environment shows observations: text or visual (env.mode; "
    "default: the environment's own, text). BabyAI has both; the visual mode's frames are for "
    "--set policy.backend=vlm.",
)
SET = typer.Option(
    [], "--set", metavar="KEY=VALUE",
    help="Set any config field, e.g. --set search.width=5 (repeatable; `mctsep config --keys` "
    "lists them).",
)


def build_config(
    config: Path | None,
    preset: str | None,
    sets: list[str],
    flags: dict[str, Any] | None = None,
    default_preset: str = "paper",
    env: str | None = None,
) -> RunConfig:
    """``config`` or ``preset`` (not both), then the non-None ``flags``, then ``sets``."""
    if config is not None and preset is not None:
        raise ConfigError(f"--config {config} and --preset {preset}: choose one (a config file "
                          "is a whole preset; change its fields with --set)")
    if config is not None:
        cfg = load_yaml(config, RunConfig)
    else:
        cfg = run_preset(preset or default_preset, env or "alfworld")
    chosen = {k: v for k, v in (flags or {}).items() if v is not None}
    if env is not None:
        chosen["env.name"] = env
    if chosen:
        cfg = apply_overrides(cfg, chosen, where="option")
    cfg = apply_overrides(cfg, sets) if sets else cfg
    return cfg
