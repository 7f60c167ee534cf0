"""Fixtures for the training tests: a tiny ChatML tokenizer + random Llama saved as a base folder.

The builders come from tests/policy/helpers.py (owned by the policy tests; imported, not copied).
The tokenizer is rebuilt here because the policy tests keep theirs in a conftest fixture.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import torch
from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
from transformers import PreTrainedTokenizerFast

from mctsep.config import TrainConfig, train_preset
from mctsep.policy.prompts import messages
from tests.policy.helpers import CANDIDATES, CHATML, CORPUS, TRAJECTORY, states, tiny_llama


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Tiny matmuls: thread hand-offs cost more than they save, badly so on a busy machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def build_tokenizer() -> PreTrainedTokenizerFast:
    backend = Tokenizer(models.BPE())
    backend.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    backend.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=1000,
        special_tokens=["<|endoftext|>", "<|im_start|>", "<|im_end|>"],
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
    )
    backend.train_from_iterator(CORPUS * 3, trainer=trainer)
    tok = PreTrainedTokenizerFast(
        tokenizer_object=backend, eos_token="<|im_end|>", pad_token="<|endoftext|>"
    )
    tok.chat_template = CHATML
    return tok


@pytest.fixture(scope="session")
def tiny_tokenizer() -> PreTrainedTokenizerFast:
    return build_tokenizer()


@pytest.fixture(scope="session")
def base_model(tmp_path_factory: pytest.TempPathFactory, tiny_tokenizer) -> Path:
    """A local HF folder (config, safetensors, tokenizer) holding the tiny random Llama."""
    folder = tmp_path_factory.mktemp("base") / "tiny-llama"
    tiny_llama(len(tiny_tokenizer)).save_pretrained(folder)
    tiny_tokenizer.save_pretrained(folder)
    return folder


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
