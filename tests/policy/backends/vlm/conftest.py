"""The tiny Qwen2-VL loaded once per module through the factory (tests/tiny_vlm.py builds it);
each test gets a fresh policy on it, so caches and counters start empty."""

from __future__ import annotations

import pytest

from mctsep.config import PolicyConfig
from mctsep.policy.backends.vlm.policy import VLMPolicy
from mctsep.policy.factory import make_policy

NOTE_TOKENS = 6  # a random model rarely closes its note: keep the generated ones short


def vlm_config(folder, **kwargs) -> PolicyConfig:
    return PolicyConfig(backend="vlm", model=str(folder), device="cpu", dtype="float32",
                        note_tokens=NOTE_TOKENS, **kwargs)


@pytest.fixture(scope="module")
def loaded_vlm(tiny_vlm) -> VLMPolicy:
    policy = make_policy(vlm_config(tiny_vlm))
    assert isinstance(policy, VLMPolicy)
    return policy


@pytest.fixture
def make_vlm(loaded_vlm):
    """A fresh VLMPolicy on the loaded model: ``make_vlm(state_representation="full")``."""

    def make(**kwargs) -> VLMPolicy:
        kwargs.setdefault("note_tokens", NOTE_TOKENS)
        return VLMPolicy(loaded_vlm.model, loaded_vlm.processor, **kwargs)

    return make
