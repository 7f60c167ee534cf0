"""Rows and configs for the training tests (the tiny base model folder is in tests/conftest.py)."""

from __future__ import annotations

from typing import Any

from mctsep.config import TrainConfig, train_preset
from mctsep.policy.prompts import messages
from tests.policy.helpers import CANDIDATES, TRAJECTORY, states


def sft_rows() -> list[dict[str, Any]]:
    """One prompt-completion row per step of the helper trajectory, with datasets.py's extras."""
    s = states()
    rows = []
    for t, (action, _) in enumerate(TRAJECTORY):
        rows.append({
            "prompt": messages(s[t], CANDIDATES),
            "completion": [{"role": "assistant", "content": action}],
            "task": "tiny/task-0",
            "actions": [a for a, _ in TRAJECTORY[: t + 1]],
            "step": t,
            "source": "expert",
        })
    return rows


def dpo_rows() -> list[dict[str, Any]]:
    """chosen = the trajectory's action, rejected = a fixed wrong candidate, plus extras."""
    s = states()
    rows = []
    for t, (action, _) in enumerate(TRAJECTORY):
        rejected = "inventory" if action != "inventory" else "look"
        rows.append({
            "prompt": messages(s[t], CANDIDATES),
            "chosen": [{"role": "assistant", "content": action}],
            "rejected": [{"role": "assistant", "content": rejected}],
            "task": "tiny/task-0",
            "actions": [a for a, _ in TRAJECTORY[:t]],
            "q_chosen": 0.9,
            "q_rejected": 0.1,
            "n_chosen": 3,
            "n_rejected": 1,
        })
    return rows


def tiny_config(**overrides: Any) -> TrainConfig:
    """Fixed batch (all rows in one step, no accumulation): successive losses are comparable."""
    base = {"batch_size": 6, "grad_accum": 1, "max_steps": 6, "device": "cpu", "lora_dropout": 0.0}
    return train_preset("tiny", **{**base, **overrides})
