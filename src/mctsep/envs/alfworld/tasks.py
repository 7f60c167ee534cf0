"""ALFWorld's task discovery: the games of a split, their goals and the paper's task types.

Separate from the engine so that listing tasks (the report, sampling, ``envs list``) never needs
textworld, and so the registry can describe ALFWorld's report columns without loading anything.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from mctsep.core.errors import EnvError
from mctsep.core.types import Task

GAMES_DIR = "json_2.1.1"
KNOWN_SPLITS = ("train", "valid_train", "valid_seen", "valid_unseen")
GENERATED_PREFIX = "generated:"

# ALFWorld folder prefix -> the paper's column names (Tables 1-2), in the paper's column order.
TASK_TYPES: dict[str, str] = {
    "pick_and_place_simple": "Pick&Place",
    "pick_clean_then_place_in_recep": "Clean&Place",
    "pick_heat_then_place_in_recep": "Heat&Place",
    "pick_cool_then_place_in_recep": "Cool&Place",
    "look_at_obj_in_light": "Look-in-Light",
    "pick_two_obj_and_place": "Pick-2&Place",
}
PAPER_TASK_TYPES: tuple[str, ...] = tuple(TASK_TYPES.values())

_GOAL_RE = re.compile(r'"Your task is to: ([^"]*?)\.?"')


def data_root(data_path: str | Path | None = None) -> Path:
    """The ALFWorld data folder: the argument, else $ALFWORLD_DATA; errors name the fix."""
    raw = data_path if data_path is not None else os.environ.get("ALFWORLD_DATA")
    if not raw:
        raise EnvError(
            "ALFWORLD_DATA is not set: point it at the folder that holds json_2.1.1/ "
            "(e.g. `mctsep data unpack ../shared/alfworld ~/.cache/mctsep/alfworld` then "
            "`export ALFWORLD_DATA=~/.cache/mctsep/alfworld`)"
        )
    root = Path(raw).expanduser()
    if not (root / GAMES_DIR).is_dir():
        raise EnvError(
            f"{root} has no {GAMES_DIR}/ folder: ALFWORLD_DATA must point at the folder that "
            f"contains {GAMES_DIR}/<split>/ (unpack the ALFWorld archives there)"
        )
    return root


def task_type_of(folder_name: str) -> str:
    prefix = folder_name.split("-", 1)[0]
    try:
        return TASK_TYPES[prefix]
    except KeyError:
        raise EnvError(
            f"unknown ALFWorld task folder '{folder_name}': expected a name starting with one "
            f"of {', '.join(TASK_TYPES)}"
        ) from None


def read_game_file(path: Path) -> dict[str, Any]:
    """Parse a ``game.tw-pddl`` file, with an error that names the file when it is broken."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise EnvError(f"game file not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise EnvError(
            f"corrupt game file {path}: not valid JSON ({exc}); re-unpack the ALFWorld archive"
        ) from None
    if not isinstance(data, dict):
        raise EnvError(f"corrupt game file {path}: it holds a JSON {type(data).__name__}, not "
                       "a game; re-unpack the ALFWorld archive")
    missing = [k for k in ("pddl_domain", "grammar", "pddl_problem") if k not in data]
    if missing:
        raise EnvError(
            f"corrupt game file {path}: missing {', '.join(missing) or 'content'}; "
            "re-unpack the ALFWorld archive"
        )
    return data


def goal_of(game: dict[str, Any], where: str) -> str:
    match = _GOAL_RE.search(game["grammar"])
    if not match:
        raise EnvError(f"corrupt game file {where}: its grammar has no 'Your task is to:' line")
    return match.group(1)


class AlfworldTasks:
    """The games of ``$ALFWORLD_DATA/json_2.1.1/<split>/``, solvable ones only, in sorted order.

    Like ALFWorld's own loader it skips games not marked solvable and the 'movable' / 'Sliced'
    variants, so the counts match the benchmark's (140 valid_seen, 200 valid_train).
    """

    def __init__(self, data_path: str | Path | None = None) -> None:
        self.root = data_root(data_path)
        self._cache: dict[str, list[Task]] = {}

    def splits(self) -> list[str]:
        base = self.root / GAMES_DIR
        return [s for s in KNOWN_SPLITS if (base / s).is_dir()]

    def tasks(self, split: str) -> list[Task]:
        if split not in self._cache:
            self._cache[split] = self._scan(split)
        return list(self._cache[split])

    def _scan(self, split: str) -> list[Task]:
        folder = self.root / GAMES_DIR / split
        if split not in KNOWN_SPLITS or not folder.is_dir():
            have = ", ".join(self.splits()) or "none"
            raise EnvError(
                f"no ALFWorld split '{split}' under {self.root / GAMES_DIR} (available: {have}); "
                f"choose one of {', '.join(KNOWN_SPLITS)}"
            )
        tasks = []
        for path in sorted(folder.glob("*/*/game.tw-pddl")):
            task_folder = path.parent.parent.name
            if "movable" in task_folder or "Sliced" in task_folder:
                continue
            game = read_game_file(path)
            if not game.get("solvable", False):
                continue
            rel = path.relative_to(self.root).as_posix()
            tasks.append(
                Task(
                    id=rel,
                    goal=goal_of(game, str(path)),
                    task_type=task_type_of(task_folder),
                    source=str(path),
                    env="alfworld",
                )
            )
        return tasks
