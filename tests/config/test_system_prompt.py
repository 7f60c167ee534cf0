"""The system turn a run config resolves to: the environment's, for its mode and for the
backend's reply. A vlm policy's is a prompt that asks for the paper's JSON reply (the paper's
Multi-Modal Prompt, or the environment's JSON one), never a text prompt's "exactly one action",
however the config was put together; an explicit policy.system_prompt always wins."""

from __future__ import annotations

import pytest

from mctsep.cli.options import build_config
from mctsep.config import PolicyConfig, RunConfig, apply_overrides, run_preset
from mctsep.envs.babyai.prompt import SYSTEM_PROMPT, VISUAL_JSON_SYSTEM_PROMPT
from mctsep.policy.multimodal import MULTIMODAL_SYSTEM_PROMPT, renderer_options
from mctsep.policy.prompts import SYSTEM_PROMPT as TEXT_ONLY
from mctsep.train.datasets import system_prompt_of


def asks_for_json(prompt: str) -> bool:
    return '"what_you_see"' in prompt and "exactly one action" not in prompt


def vlm_prompt(cfg: RunConfig) -> str:
    """The system turn the vlm policy (and its training rows) would use."""
    return renderer_options(cfg.policy)["system_prompt"]


@pytest.mark.parametrize("how", ["yaml", "set after preset", "flags", "paper_visual preset"])
def test_the_vlm_backend_gets_a_json_prompt_however_the_config_is_made(how) -> None:
    if how == "yaml":
        cfg = RunConfig.model_validate({"env": {"name": "babyai", "mode": "visual"},
                                        "policy": {"backend": "vlm"}})
    elif how == "set after preset":  # the preset resolved the text prompt first
        assert run_preset("cpu", "babyai").policy.system_prompt == SYSTEM_PROMPT
        cfg = build_config(None, "cpu", ["policy.backend=vlm", "env.mode=visual"],
                           env="babyai")
    elif how == "flags":
        cfg = build_config(None, None, ["policy.backend=vlm"], env="babyai",
                           flags={"env.mode": "visual"})
    else:
        cfg = build_config(None, "paper_visual", [], env="babyai")
    assert cfg.policy.backend == "vlm"
    assert cfg.policy.system_prompt == VISUAL_JSON_SYSTEM_PROMPT
    assert asks_for_json(vlm_prompt(cfg))


def test_without_a_json_prompt_of_its_own_an_env_gives_the_papers_multimodal_prompt() -> None:
    cfg = apply_overrides(run_preset("cpu", "alfworld"), ["policy.backend=vlm"])
    assert cfg.policy.system_prompt is None  # the paper's, for the backend's reply
    assert vlm_prompt(cfg) == MULTIMODAL_SYSTEM_PROMPT and asks_for_json(vlm_prompt(cfg))
    assert system_prompt_of(RunConfig().policy) == TEXT_ONLY  # the text backend: Text-Only


def test_switching_back_or_changing_env_re_derives_and_an_explicit_prompt_stays() -> None:
    vlm = build_config(None, "cpu", ["policy.backend=vlm", "env.mode=visual"], env="babyai")
    back = apply_overrides(vlm, ["policy.backend=hf", "env.mode=text"])
    assert back.policy.system_prompt == SYSTEM_PROMPT
    moved = apply_overrides(run_preset("cpu", "babyai"), ["env.name=alfworld"])
    assert moved.policy.system_prompt is None  # not BabyAI's any more
    mine = apply_overrides(vlm, ["policy.system_prompt=Answer in JSON."])
    assert apply_overrides(mine, ["env.mode=text"]).policy.system_prompt == "Answer in JSON."
    assert RunConfig.model_validate({"env": {"name": "babyai"}, "policy": PolicyConfig(
        backend="vlm", system_prompt="Mine.").model_dump()}).policy.system_prompt == "Mine."
