"""Environment names -> everything the layers above need to know about an environment.

An environment registers one ``EnvSpec``: how to list its tasks, how to build an engine, which
task types its reports have as columns (in order), how its per-task files are named, how a task
written on another machine is found on this one, and the published rows its results sit beside.
Search, collection, the pipeline and evaluation read only this, so a new environment is one new
package under ``envs/`` plus one ``register`` call, and nothing else changes.

Built-in environments register when their package is imported; ``get`` imports them on first
use (``BUILTIN``), so listing names costs no engine import.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mctsep.core.errors import EnvError
from mctsep.core.types import Task
from mctsep.envs.base import Env, TaskSource

# name -> the module whose import registers it
BUILTIN: dict[str, str] = {
    "alfworld": "mctsep.envs.alfworld",
    "babyai": "mctsep.envs.babyai",
    "generated": "mctsep.envs.alfworld",
    "webshop": "mctsep.envs.webshop",
}


def generic_slug(task: Task) -> str:
    return task.id.replace("/", "__")


def same_task(task: Task, data_path: str | Path | None) -> Task:
    return task


def no_version(data_path: str | Path | None) -> str:
    return ""


@dataclass(frozen=True)
class EnvSpec:
    """One registered environment.

    ``tasks(data_path)`` builds its task source; ``make(max_steps)`` one engine instance (an
    environment with several ``modes`` is built as ``make(max_steps, mode)``: call ``engine``);
    ``task_types`` are the report's columns in order; ``slug(task)`` a file name for a task's
    outputs; ``resolve(task, data_path)`` finds a task written elsewhere on this machine;
    ``published`` holds rows of other methods' results for comparison tables (dicts with
    method, model, split, attempts, success, steps: one value per column, "All" first);
    ``splits`` names the default train and evaluation splits; ``version(data_path)`` names
    the data set's version, the same on every machine holding it (output folders record it);
    ``start_progress(task)``, where the env can tell without playing, is r_o of the task's first
    state (``mctsep envs check``: a task that pays partial reward for nothing skews B and P);
    ``metric`` what an evaluation's headline is: "success" (the share of won tasks) or "reward"
    (the mean final outcome reward, WebShop's score), with success beside it either way.

    Modes (``env.mode``): how observations are given, the first of ``modes`` being the default
    (BabyAI: "text", a description of the view, or "visual", its frame); ``missing_modes`` says,
    for a mode the environment lacks, why (ALFWorld's visual mode needs AI2-THOR).

    Prompts, where ``policy.system_prompt`` is left None: ``system_prompt`` the system turn of a
    policy that answers with the action alone, in the default mode (None: the paper's Text-Only
    Prompt, written for ALFWorld), ``mode_prompts`` that turn in another mode; ``json_prompts``
    per mode the turn of a policy that answers the paper's JSON (``{"what_you_see": ...,
    "action": ...}``: the vlm backend), which must ask for that reply (absent: the paper's
    Multi-Modal Prompt). ``prompt(mode, json_reply)`` picks one.
    """

    name: str
    tasks: Callable[[str | Path | None], TaskSource]
    make: Callable[[int], Env]
    task_types: tuple[str, ...]
    train_split: str = "train"
    eval_split: str = "test"
    slug: Callable[[Task], str] = generic_slug
    resolve: Callable[[Task, str | Path | None], Task] = same_task
    published: tuple[dict[str, Any], ...] = field(default=())
    published_split: str = ""
    version: Callable[[str | Path | None], str] = no_version
    start_progress: Callable[[Task], float] | None = None
    system_prompt: str | None = None
    metric: str = "success"
    modes: tuple[str, ...] = ("text",)
    missing_modes: Mapping[str, str] = field(default_factory=dict)
    mode_prompts: Mapping[str, str] = field(default_factory=dict)
    json_prompts: Mapping[str, str] = field(default_factory=dict)

    @property
    def default_mode(self) -> str:
        return self.modes[0]

    def mode(self, mode: str | None) -> str:
        """``mode`` (None: the default) if this environment has it, else a one-line EnvError
        that names its modes and, where known, why the mode asked for is not among them."""
        if mode is None:
            return self.default_mode
        if mode in self.modes:
            return mode
        why = self.missing_modes.get(mode)
        raise EnvError(f"env.mode={mode}: the {self.name} environment has no {mode} mode (it "
                       f"has {', '.join(self.modes)})" + (f": {why}" if why else ""))

    def engine(self, max_steps: int, mode: str | None = None) -> Env:
        """One engine in ``mode`` (None: the default)."""
        chosen = self.mode(mode)
        return self.make(max_steps, chosen) if len(self.modes) > 1 else self.make(max_steps)

    def prompt(self, mode: str | None, json_reply: bool) -> str | None:
        """The system turn for a policy in ``mode`` that answers with the action alone, or
        (``json_reply``) with the paper's JSON; None: the paper's prompt of that kind."""
        chosen = self.mode(mode)
        if json_reply:
            return self.json_prompts.get(chosen)
        return self.mode_prompts.get(chosen, self.system_prompt)


_REGISTRY: dict[str, EnvSpec] = {}


def register(spec: EnvSpec) -> EnvSpec:
    """Make ``spec`` available under ``spec.name`` (again: the newer registration wins)."""
    _REGISTRY[spec.name] = spec
    return spec


def names() -> list[str]:
    return sorted({*BUILTIN, *_REGISTRY})


def get(name: str) -> EnvSpec:
    if name not in _REGISTRY and name in BUILTIN:
        importlib.import_module(BUILTIN[name])
    try:
        return _REGISTRY[name]
    except KeyError:
        known = ", ".join(names())
        raise EnvError(f"unknown environment '{name}': choose one of {known}") from None


def task_source(env: str, data_path: str | Path | None = None) -> TaskSource:
    return get(env).tasks(data_path)


def make_env(env: str, max_steps: int = 50, mode: str | None = None) -> Env:
    """One engine of ``env`` in ``mode`` (None: its default; ``EnvSpec.mode`` checks it)."""
    return get(env).engine(max_steps, mode)


def engine_of(task: Task) -> EnvSpec:
    """The spec whose engine plays ``task`` (its ``env`` field)."""
    return get(task.env)


def slug_of(task: Task) -> str:
    """The file name (without suffix) of a task's trees, episodes and pages."""
    return engine_of(task).slug(task)


def resolve_task(raw: dict[str, Any] | Task, data_path: str | Path | None = None) -> Task:
    """A task written on another machine (a dict from a tree or row file), found here."""
    task = raw if isinstance(raw, Task) else Task(**raw)
    return engine_of(task).resolve(task, data_path)
