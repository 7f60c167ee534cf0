"""``mctsep config``: the resolved config of a file / preset / --set, or every key with its help."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
import yaml
from pydantic import BaseModel
from rich.console import Console
from rich.table import Table

from mctsep.cli.options import CONFIG, SET, build_config
from mctsep.cli.tables import print_table
from mctsep.config import RUN_PRESETS, RunConfig

console = Console()


def keys(model: type[BaseModel] = RunConfig, prefix: str = "") -> list[tuple[str, Any, str]]:
    """(dotted key, default, description) of every leaf field, in the tree's order."""
    out = []
    for name, field in model.model_fields.items():
        kind = field.annotation
        if isinstance(kind, type) and issubclass(kind, BaseModel):
            out += keys(kind, f"{prefix}{name}.")
            continue
        default = field.get_default(call_default_factory=True)
        out.append((f"{prefix}{name}", default, field.description or ""))
    return out


def config(
    file: Path | None = CONFIG,
    preset: str | None = typer.Option(None, help=f"A run preset: {', '.join(RUN_PRESETS)}."),
    sets: list[str] = SET,
    env: str | None = typer.Option(
        None, "--env", help="The environment the preset is for (default: alfworld; the "
        "paper_visual preset needs one with a visual mode: babyai)."),
    list_keys: bool = typer.Option(False, "--keys", help="List every key, default and meaning."),
) -> None:
    """Print the config that --config / --preset / --set resolve to (YAML), or every key."""
    if list_keys:
        table = Table(title="config keys (set any with --set key=value)")
        for col in ("key", "default", "meaning"):
            table.add_column(col, overflow="fold")
        for key, default, help_text in keys():
            table.add_row(key, repr(default), help_text)
        print_table(console, table)
        return
    cfg = build_config(file, preset, sets, default_preset="cpu", env=env)
    console.print(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False), end="",
                  highlight=False, markup=False)
