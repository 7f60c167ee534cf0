"""Named starting points: search budgets, training scales, and whole runs.

A preset is a partial config; the CLI applies ``--set`` overrides on top of it. Run presets:
``paper`` (the paper's settings), ``cpu`` (SmolLM2-135M visibly learning on a laptop CPU),
``tiny`` (seconds, for smoke runs and tests) and ``demo`` (the README's main job).
"""

from __future__ import annotations

from typing import Any

from mctsep.config.schema import (
    EnvConfig,
    LoopConfig,
    PolicyConfig,
    RunConfig,
    SearchConfig,
    TrainConfig,
)
from mctsep.core.errors import ConfigError

SEARCH_PRESETS: dict[str, dict[str, Any]] = {
    # The paper's setting: "max depth=10, width=3, simulations=3".
    "paper": {"simulations": 3, "max_depth": 10, "width": 3},
    # Seconds per task on a laptop CPU, for smoke runs and tests.
    "tiny": {"simulations": 2, "max_depth": 4, "width": 2, "max_moves": 8},
}

TRAIN_PRESETS: dict[str, dict[str, Any]] = {
    # The paper's single-modal setting (TrainConfig's defaults).
    "paper": {},
    # SmolLM2-135M on a small CPU: forward + backward of a 400-token row takes ~5-8 s on 2
    # busy cores, so a stage of 20 steps x 2 rows takes ~5 minutes. Shorter prompts, a bounded
    # number of steps and a LoRA-sized learning rate (on one fixed batch the SFT loss halves in
    # 3 steps), so the model visibly learns within those steps.
    "cpu": {
        "learning_rate": 3e-4,
        "dpo_learning_rate": 1e-4,
        "epochs": 1.0,
        "max_steps": 20,
        "grad_accum": 2,
        "max_length": 1024,
        # constant, no warmup: in 20 steps a warmup step is a wasted step (lr 0)
        "lr_scheduler": "constant",
        "gradient_checkpointing": False,
    },
    # Seconds, for smoke runs and tests: learns a handful of rows, nothing more.
    "tiny": {
        "learning_rate": 1e-3,
        "epochs": 1.0,
        "max_steps": 4,
        "grad_accum": 1,
        "max_length": 512,
        "lr_scheduler": "constant",
        "gradient_checkpointing": False,
    },
}


def _preset(kind: str, presets: dict[str, Any], name: str, overrides: dict) -> dict:
    if name not in presets:
        raise ConfigError(f"unknown {kind} preset '{name}': choose one of {', '.join(presets)}")
    return {**presets[name], **overrides}


def search_preset(name: str, **overrides: Any) -> SearchConfig:
    return SearchConfig(**_preset("search", SEARCH_PRESETS, name, overrides))


def train_preset(name: str, **overrides: Any) -> TrainConfig:
    return TrainConfig(**_preset("train", TRAIN_PRESETS, name, overrides))


def demo_config(env: str) -> RunConfig:
    """Sized to finish within 15 minutes on a 2-core CPU with SmolLM2-135M: 6 evaluation tasks
    (one per type) capped at 15 steps, 64 expert walkthroughs (one {"messages"} row each, as
    configs/alfworld_cpu.yaml trains), MCTS with the paper's width and simulations on 2 tasks
    (lookahead 5, 8 moves, flattened priors), one epoch per training stage. Inference in the
    dtype the machine runs fastest (``dtype: auto``: bfloat16 only on a CPU with bf16 kernels)."""
    from mctsep.envs import registry

    return RunConfig(
        env=EnvConfig(name=env, max_steps=15),
        policy=PolicyConfig(list_candidates=False),
        search=search_preset("paper", max_moves=8, max_depth=5, prior_temperature=10.0),
        # one epoch of batches of 4 rows: 16 optimizer steps on the expert rows
        train=train_preset("cpu", max_steps=None, grad_accum=4, learning_rate=4e-4,
                           max_length=2048),
        loop=LoopConfig(
            iterations=1, expert_split="train", expert_tasks=64, search_split="train",
            search_tasks=2, eval_split=registry.get(env).eval_split, eval_limit=6,
            eval_sample="stratified",
        ),
    )


def run_preset(name: str, env: str = "alfworld") -> RunConfig:
    """A whole run's config: ``paper``, ``cpu``, ``tiny`` or ``demo``, on ``env``."""
    if name == "demo":
        return demo_config(env)
    search = {"paper": "paper", "cpu": "paper", "tiny": "tiny"}
    if name not in search:
        raise ConfigError(f"unknown run preset '{name}': choose one of {', '.join(RUN_PRESETS)}")
    from mctsep.envs import registry

    spec = registry.get(env)
    loop = LoopConfig(expert_split=spec.train_split, search_split=spec.train_split,
                      eval_split=spec.eval_split)
    return RunConfig(env=EnvConfig(name=env), search=search_preset(search[name]),
                     train=train_preset(name), loop=loop)


RUN_PRESETS = ("paper", "cpu", "tiny", "demo")
