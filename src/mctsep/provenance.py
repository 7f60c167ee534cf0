"""The settings that determine what an output folder holds, for ``core.folder.claim``.

A folder may be resumed, extended with more tasks, or searched on more workers; it may not be
filled by other settings. So each kind records what changes its content and leaves out what
does not: which tasks (a folder grows task by task), how many workers, where the files lie
(model and adapter are identified by content, the data by its version: a run moved to another
machine resumes), and the prefix cache's size.
"""

from __future__ import annotations

from collections.abc import Mapping
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

from mctsep.config import PolicyConfig, RunConfig
from mctsep.config.loading import INTRODUCED
from mctsep.core import folder


def claim(
    out: Path, kind: str, settings: Mapping[str, Any], force: bool = False
) -> AbstractContextManager[Path]:
    """``core.folder.claim`` with the meaning of keys added since a folder was recorded."""
    return folder.claim(out, kind, settings, force=force, implied=INTRODUCED)

# Fields that never change what a policy answers (paths are replaced by content digests).
_POLICY_LEFT_OUT = {"model", "adapter", "critic_model", "device"}
_HF_LEFT_OUT = {"cache_entries", "cache_mb"}
# Search fields that change how fast a tree is built, never the tree.
_SEARCH_LEFT_OUT = {"memoise"}
# Training fields that change how a stage survives a kill or how fast it runs, never what it
# trains.
_TRAIN_LEFT_OUT = {"checkpoint_steps", "dpo_shared_prompt"}


def _search(cfg: RunConfig) -> dict[str, Any]:
    data = cfg.search.model_dump(mode="json")
    for key in _SEARCH_LEFT_OUT:
        data.pop(key, None)
    return data


def policy_settings(cfg: PolicyConfig) -> dict[str, Any]:
    from mctsep.policy.factory import policy_identity

    data = cfg.model_dump(mode="json")
    for key in _POLICY_LEFT_OUT:
        data.pop(key, None)
    for key in _HF_LEFT_OUT:
        data["hf"].pop(key, None)
    return {**data, "weights": policy_identity(cfg)}


def data_settings(cfg: RunConfig) -> dict[str, Any]:
    """The environment's name, data version and observation mode (as configured: None is the
    environment's default, which every folder made before modes existed was played in)."""
    from mctsep.envs import registry

    return {"name": cfg.env.name, "version": registry.get(cfg.env.name).version(cfg.env.data_path),
            "mode": cfg.env.mode}


def search_settings(cfg: RunConfig, engine_max_steps: int) -> dict[str, Any]:
    return {
        "env": {**data_settings(cfg), "max_steps": engine_max_steps},
        "search": _search(cfg),
        "policy": policy_settings(cfg.policy),
    }


def eval_settings(cfg: RunConfig, split: str, decode: str) -> dict[str, Any]:
    return {
        "env": {**data_settings(cfg), "max_steps": cfg.env.max_steps},
        "split": split,
        "decode": decode,
        "policy": policy_settings(cfg.policy),
    }


def run_settings(cfg: RunConfig) -> dict[str, Any]:
    """A run's whole config but where it runs (parallel.*), with weights and data identified."""
    data = cfg.model_dump(mode="json")
    data.pop("parallel", None)
    data["search"] = _search(cfg)
    for key in _TRAIN_LEFT_OUT:
        data["train"].pop(key, None)
    data["policy"] = policy_settings(cfg.policy)
    data["env"] = {**data["env"], **data_settings(cfg)}
    data["env"].pop("data_path", None)
    return data
