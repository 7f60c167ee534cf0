"""TRL's SFT and DPO on image rows with the tiny Qwen2-VL: a step each, adapters the vlm policy
loads back, the vision tower trained in SFT and left as it was in DPO (paper, multi-modal)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from mctsep.config import PolicyConfig
from mctsep.core.errors import TrainError
from mctsep.core.frames import FrameStore
from mctsep.envs.babyai import BabyAITasks
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.policy.backends.vlm.policy import VLMPolicy
from mctsep.policy.factory import make_policy
from mctsep.search.extract import Preference
from mctsep.train.datasets import dpo_rows, sft_rows
from mctsep.train.dpo import train_dpo
from mctsep.train.expert import expert_trajectories
from mctsep.train.output import LOG_FILE
from mctsep.train.preference import preference_metrics
from mctsep.train.sft import train_sft
from tests.train.conftest import sft_rows as text_sft_rows
from tests.train.conftest import tiny_config

pytestmark = pytest.mark.slow
WEIGHTS = "adapter_model.safetensors"


def config(**overrides):
    return tiny_config(**{"batch_size": 2, "max_steps": 1, "max_length": 2048, **overrides})


def policy_config(folder: Path, adapter: Path | None = None) -> PolicyConfig:
    return PolicyConfig(backend="vlm", model=str(folder), device="cpu", dtype="float32",
                        note_tokens=4, adapter=str(adapter) if adapter else None)


@pytest.fixture(scope="module")
def rows(tiny_vlm, tmp_path_factory):
    """Two SFT rows and two DPO rows of BabyAI visual expert steps, frames on disk."""
    frames = FrameStore(tmp_path_factory.mktemp("rows") / "frames")
    (traj,) = expert_trajectories(BabyAIEnv(max_steps=30, mode="visual"),
                                  BabyAITasks().tasks("train")[:1])
    sft = sft_rows([traj], policy_config(tiny_vlm), frames)[:2]
    pairs = [Preference(traj.task, traj.state.upto(t), traj.candidates[t], traj.actions[t],
                        next(c for c in traj.candidates[t] if c != traj.actions[t]), 1.0, 0.0,
                        2, 1, t, note=traj.state.notes[t]) for t in (0, 1)]
    return sft, dpo_rows(pairs, policy_config(tiny_vlm), frames)


@pytest.fixture(scope="module")
def sft_adapter(tiny_vlm, rows, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sft") / "adapter"
    result = train_sft(tiny_vlm, rows[0], out, config())
    assert result.steps == 1 and len(result.losses) == 1
    return out


def _split(weights: dict[str, torch.Tensor]) -> tuple[dict, dict]:
    """(vision-tower LoRA tensors, language-backbone LoRA tensors)."""
    tower = {k: v for k, v in weights.items() if ".visual." in k}
    return tower, {k: v for k, v in weights.items() if ".language_model." in k}


def test_sft_trains_the_vision_tower_too_and_the_policy_loads_it(tiny_vlm, sft_adapter) -> None:
    log = json.loads((sft_adapter / LOG_FILE).read_text())
    assert log["row_format"] == "vision" and log["global_step"] == 1
    tower, language = _split(load_file(sft_adapter / WEIGHTS))
    assert tower and language  # LoRA on the vision tower's linear layers too
    assert any(v.abs().sum() > 0 for k, v in tower.items() if "lora_B" in k)  # and it learnt
    policy = make_policy(policy_config(tiny_vlm, sft_adapter))
    assert isinstance(policy, VLMPolicy)
    base = make_policy(policy_config(tiny_vlm))
    from tests.policy.test_multimodal import visual_states

    state = visual_states()[1]
    candidates = ["turn left", "turn right", "go forward"]
    assert policy.prior(state, candidates) != pytest.approx(base.prior(state, candidates),
                                                            abs=1e-6)


def test_sft_without_the_tower_puts_lora_on_the_backbone_only(tiny_vlm, rows, tmp_path) -> None:
    train_sft(tiny_vlm, rows[0], tmp_path / "a", config(vision_sft=False))
    tower, language = _split(load_file(tmp_path / "a" / WEIGHTS))
    assert language and not tower


def test_dpo_trains_the_backbone_only_from_the_sft_adapter(tiny_vlm, rows, sft_adapter,
                                                           tmp_path) -> None:
    result = train_dpo(tiny_vlm, rows[1], tmp_path / "dpo", config(), adapter=sft_adapter)
    first = next(e for e in result.log_history if "loss" in e)
    assert "rewards/margins" in first and result.steps == 1
    before_tower, before_language = _split(load_file(sft_adapter / WEIGHTS))
    after_tower, after_language = _split(load_file(tmp_path / "dpo" / WEIGHTS))
    assert before_tower.keys() == after_tower.keys()
    assert all(torch.equal(before_tower[k], after_tower[k]) for k in before_tower)  # frozen
    assert any(not torch.equal(before_language[k], after_language[k]) for k in before_language)
    assert isinstance(make_policy(policy_config(tiny_vlm, tmp_path / "dpo")), VLMPolicy)
    metrics = preference_metrics(tiny_vlm, tmp_path / "dpo", rows[1], sft_adapter)
    assert metrics.rows == 2 and len(metrics.row_gaps) == 2


def test_a_fresh_dpo_adapter_is_on_the_backbone_and_starts_at_the_reference(
    tiny_vlm, rows, tmp_path,
) -> None:
    before = preference_metrics(tiny_vlm, None, rows[1])
    assert before.margin == pytest.approx(0.0, abs=1e-6)  # the policy is the reference
    result = train_dpo(tiny_vlm, rows[1], tmp_path / "d", config())
    assert next(e for e in result.log_history if "loss" in e)["loss"] == pytest.approx(
        0.6931, abs=1e-3)  # log 2: pi == pi_ref at the first step
    tower, language = _split(load_file(tmp_path / "d" / WEIGHTS))
    assert language and not tower


def test_rows_and_models_that_do_not_fit_are_one_line_errors(tiny_vlm, base_model, rows,
                                                             tmp_path) -> None:
    cases = [
        (lambda: train_sft(base_model, rows[0], tmp_path / "x", config()), "need a vision"),
        (lambda: train_sft(tiny_vlm, text_sft_rows(), tmp_path / "x", config()),
         "is a vision-language model"),
        (lambda: train_dpo(tiny_vlm, rows[1], tmp_path / "x",
                           config(precompute_reference=True)), "not supported for vision"),
        (lambda: train_sft(tiny_vlm, [{**rows[0][0], "images": []}], tmp_path / "x", config()),
         "1 image placeholders but 0 images"),
    ]
    for call, message in cases:
        with pytest.raises(TrainError, match=message) as info:
            call()
        assert "\n" not in str(info.value)
    assert not (tmp_path / "x").exists()
