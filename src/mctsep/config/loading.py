"""Configs from YAML files and ``--set key.path=value`` overrides, with one-line errors.

Overrides are parsed as YAML scalars (``--set search.width=5``, ``--set policy.model=null``,
``--set search.exclude_actions=[help,look]``) and validated by the same models as a file, so a
misspelt key or a bad value is refused with the key's full path and the fix.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from mctsep.config.schema import HF_KEYS_MOVED
from mctsep.core.errors import ConfigError, UserError

M = TypeVar("M", bound=BaseModel)

# Keys renamed since configs were first written: old dotted path -> new dotted path.
RENAMED: dict[str, str] = {
    **{f"policy.{k}": f"policy.hf.{k}" for k in HF_KEYS_MOVED},
    "search.max_steps": "search.max_moves",
}

# Keys added after runs were archived, with the value that reproduces what those runs did. A
# run folder's config.yaml lists every key, so one that lacks a key was written before it
# existed (``with_introduced``); an output folder's settings.json likewise (core.folder).
INTRODUCED: dict[str, Any] = {
    "search.pair_rule": "paper",
    "search.renormalise_prior": True,
    "policy.action_score": "mean",
    # before WebShop no environment took free text and every prompt was the paper's
    "policy.text_proposals": 3,
    "policy.proposal_temperature": 1.0,
    "policy.system_prompt": None,
    "loop.eval_sft_on_b": False,
    "train.adapter_dtype": None,
    # before the vlm backend every policy was a text one, which these two do not change
    "policy.state_representation": "selective",
    "policy.note_tokens": 64,
    "loop.unseen_search_tasks": False,
    # before env.mode every environment had one mode; before the vlm trainers no LoRA was on a
    # vision tower (these two only matter to a vision-language base model)
    "env.mode": None,
    "train.vision_sft": True,
    "train.vision_dpo": False,
    "loop.eval_without_b": False,
    "loop.eval_text_proposals": None,
    "loop.task_sample": "stratified",
    "search.skip_idle": False,
    # before it the base model was evaluated first
    "loop.eval_base_last": False,
    "train.rpo_alpha": 0.0,
    # before it the search sampled its split whatever phase 1 had imitated
    "loop.search_unimitated_tasks": False,
    "train.b_epochs": None,
    "search.b_rule": "all",
    "loop.carry": "after_dpo",
    "loop.b_scope": "iteration",
    "loop.lr_decay": 1.0,
}


def with_introduced(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` (a full config as nested dicts) with each introduced key it lacks set to the
    value it implied; sections it lacks are left to their defaults."""
    for key, value in INTRODUCED.items():
        *parents, leaf = key.split(".")
        node = data
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict) and leaf not in node:
            node[leaf] = value
    return data


def validation_message(exc: ValidationError, where: str) -> str:
    first = exc.errors()[0]
    key = ".".join(str(p) for p in first["loc"])
    msg = first["msg"]
    if first["type"] == "extra_forbidden":
        msg = "no such key (mctsep config lists every key)"
    return f"{where}: bad config key '{key}': {msg}"


def validate(model: type[M], data: Any, where: str) -> M:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(validation_message(exc, where)) from exc
    except UserError as exc:  # a field validator's own message (e.g. an unknown environment)
        raise ConfigError(f"{where}: {exc}") from exc


def read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except FileNotFoundError as exc:
        raise ConfigError(f"config file not found: {path}") from exc
    except IsADirectoryError as exc:
        raise ConfigError(f"{path} is a folder: pass a config YAML file") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path} is not UTF-8 text: pass a config YAML file") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a config is a mapping of sections, not {type(data).__name__}")
    return data


def load_yaml(path: Path, model: type[M]) -> M:
    return validate(model, read_yaml(path), str(path))


def parse_override(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set {text!r}: write key.path=value, e.g. --set search.width=5")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError:
        value = raw
    return key.strip(), value


def apply_overrides(cfg: M, overrides: list[str] | dict[str, Any], where: str = "--set") -> M:
    """``cfg`` with each ``key.path=value`` set, validated as a whole (a new object)."""
    items = overrides.items() if isinstance(overrides, dict) else map(parse_override, overrides)
    dump = getattr(cfg, "dump_for_overrides", None)  # RunConfig: derived values re-derived
    data = dump() if dump is not None else cfg.model_dump(mode="python")
    for key, value in items:
        key = RENAMED.get(key, key)
        *parents, leaf = key.split(".")
        node: Any = data
        for i, part in enumerate(parents):
            if not isinstance(node, dict) or part not in node or not isinstance(node[part], dict):
                raise ConfigError(f"{where} {key}: no config section "
                                  f"'{'.'.join(parents[: i + 1])}' (mctsep config lists them)")
            node = node[part]
        if leaf not in node:
            raise ConfigError(f"{where} {key}: no such key (mctsep config lists every key)")
        node[leaf] = value
    return validate(type(cfg), data, where)
