"""Named starting points: search budgets, training scales, and whole runs.

A preset is a partial config; the CLI applies ``--set`` overrides on top of it. Run presets:
``paper`` (the paper's settings), ``paper_visual`` (the paper's multi-modal settings: the vlm
backend on the environment's visual mode; give it ``--model`` a vision-language model folder),
``cpu`` (SmolLM2-135M visibly learning on a laptop CPU), ``tiny`` (seconds, for smoke runs and
tests) and ``demo`` (the README's main job).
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
    # The paper's multi-modal setting (Qwen2-VL-7B): "unfreezing the vision tower during
    # fine-tuning with a learning rate of 1e-4 and a batch size of 4 per device. For multi-modal
    # DPO, only the backbone is fine-tuned, with the learning rate reduced to 5e-6"; LoRA rank
    # 16, sigmoid loss, beta 0.5 as in every setting. What it does not restate (2048 tokens,
    # cosine, 2 epochs, 8 accumulation steps) is the single-modal setting's.
    "paper_visual": {
        "learning_rate": 1e-4,
        "dpo_learning_rate": 5e-6,
        "batch_size": 4,
        "vision_sft": True,
        "vision_dpo": False,
        "lora_rank": 16,
        "loss_type": "sigmoid",
        "beta": 0.5,
    },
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
    """Sized to finish within 10 minutes on a 2-core CPU with SmolLM2-135M (WebShop: 15): 6
    evaluation tasks (one per type) capped at 15 steps, 16 expert walkthroughs (one {"messages"}
    row each, as configs/alfworld_cpu.yaml trains), MCTS with the paper's width and simulations
    on 2 tasks (lookahead 5, 8 moves, flattened priors), one epoch per training stage. Inference
    in the dtype the machine runs fastest (``dtype: auto``: bfloat16 only on a CPU with bf16
    kernels). It proves every stage runs; the effect is measured by the reference runs."""
    from mctsep.envs import registry

    spec = registry.get(env)
    # Expert SFT is compute-bound (forward + backward of every row: ~6 s per 600-token row on
    # 2 cores), so the walkthroughs set the demo's time: 16 rows (on the generated games 64 took
    # 6.7 of 12.8 minutes, 32 took 3.4 of 11.5), one optimizer step per row, as many steps as
    # 64 rows in batches of 4 gave, for the same cost (4 steps left the search's rollouts
    # opening and closing one drawer, and B and P empty). WebShop's rows are
    # ~3x longer (a results page lists ten titles and prices: ~26 s per row in float32), so its
    # demo imitates 12 (16 took 15:01 in all with float32 inference) and keeps rows up to 4,096
    # tokens; its time goes to generated queries (~70 ms a token), so it
    # writes one query per search page (the greedy one; the instruction is the other
    # candidate), caps it at 32 tokens (an instruction is ~20) and evaluates 3 goals.
    shop = spec.metric == "reward"
    return RunConfig(
        env=EnvConfig(name=env, max_steps=15),
        policy=PolicyConfig(list_candidates=False,
                            **({"max_new_tokens": 32, "text_proposals": 1} if shop else {})),
        search=search_preset("paper", max_moves=8, max_depth=5, prior_temperature=10.0),
        # one epoch, one row per optimizer step: 16 steps on the expert rows
        train=train_preset("cpu", max_steps=None, grad_accum=1, learning_rate=4e-4,
                           max_length=4096 if shop else 2048),
        loop=LoopConfig(
            iterations=1, expert_split=spec.train_split, expert_tasks=12 if shop else 16,
            search_split=spec.train_split, search_tasks=2, eval_split=spec.eval_split,
            eval_limit=3 if shop else 6, eval_sample="stratified",
        ),
    )


def run_preset(name: str, env: str = "alfworld") -> RunConfig:
    """A whole run's config: ``paper``, ``paper_visual``, ``cpu``, ``tiny`` or ``demo``, on
    ``env`` (``paper_visual`` needs an environment with a visual mode: BabyAI)."""
    if name == "demo":
        return demo_config(env)
    search = {"paper": "paper", "paper_visual": "paper", "cpu": "paper", "tiny": "tiny"}
    if name not in search:
        raise ConfigError(f"unknown run preset '{name}': choose one of {', '.join(RUN_PRESETS)}")
    from mctsep.envs import registry

    spec = registry.get(env)
    loop = LoopConfig(expert_split=spec.train_split, search_split=spec.train_split,
                      eval_split=spec.eval_split)
    visual = name == "paper_visual"
    return RunConfig(env=EnvConfig(name=env, mode="visual" if visual else None),
                     policy=PolicyConfig(backend="vlm" if visual else "hf"),
                     search=search_preset(search[name]), train=train_preset(name), loop=loop)


RUN_PRESETS = ("paper", "paper_visual", "cpu", "tiny", "demo")
