"""mctsep: train LLM agents with Monte Carlo Tree Search and online preference optimisation.

The layers (docs/architecture.md): ``core`` (types, state, errors, io), ``config``, ``envs``
(environments behind one protocol, a registry), ``policy`` (the model behind one protocol, a
factory), ``search`` (MCTS, B and P), ``collect`` (many searches), ``train`` (TRL + PEFT),
``evaluate``, ``analysis``, ``pipeline`` (Algorithm 1), ``report`` and ``cli``.

The public API is importable from here; names load on first use, so ``import mctsep`` stays
cheap (no torch, no engine).
"""

from __future__ import annotations

import mctsep.core.offline  # noqa: F401  (first: hub offline before any hub library is imported)

# isort: split

import importlib
from typing import Any

__version__ = "0.1.0"

_API: dict[str, str] = {
    # core
    "Task": "mctsep.core.types",
    "Step": "mctsep.core.types",
    "Snapshot": "mctsep.core.types",
    "Observation": "mctsep.core.types",
    "State": "mctsep.core.state",
    "UserError": "mctsep.core.errors",
    # config
    "RunConfig": "mctsep.config",
    "EnvConfig": "mctsep.config",
    "PolicyConfig": "mctsep.config",
    "SearchConfig": "mctsep.config",
    "TrainConfig": "mctsep.config",
    "LoopConfig": "mctsep.config",
    "ParallelConfig": "mctsep.config",
    "run_preset": "mctsep.config",
    "apply_overrides": "mctsep.config",
    # environments
    "Env": "mctsep.envs.base",
    "TaskSource": "mctsep.envs.base",
    "Oracle": "mctsep.envs.base",
    "EnvSpec": "mctsep.envs.registry",
    "register_env": "mctsep.envs.registry:register",
    "make_env": "mctsep.envs.registry",
    "task_source": "mctsep.envs.registry",
    # policy
    "Policy": "mctsep.policy.base",
    "GenerativePolicy": "mctsep.policy.base",
    "make_policy": "mctsep.policy.factory",
    # search and collection
    "MCTS": "mctsep.search.mcts",
    "Tree": "mctsep.search.tree",
    "success_trajectories": "mctsep.search.extract",
    "preference_pairs": "mctsep.search.extract",
    "collect": "mctsep.collect",
    "make_searcher": "mctsep.collect",
    # training, evaluation, the algorithm
    "train_sft": "mctsep.train.sft",
    "train_dpo": "mctsep.train.dpo",
    "evaluate": "mctsep.evaluate",
    "Pipeline": "mctsep.pipeline",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name not in _API:
        raise AttributeError(f"module 'mctsep' has no attribute {name!r}")
    module, _, attr = _API[name].partition(":")
    value = getattr(importlib.import_module(module), attr or name)
    globals()[name] = value
    return value
