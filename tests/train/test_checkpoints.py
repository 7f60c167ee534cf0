"""A training stage killed part-way resumes from its last checkpoint and ends where an unbroken
stage ends; checkpoints of other inputs are never resumed; nothing stays once the stage is done."""

from __future__ import annotations

from pathlib import Path

import pytest
from safetensors.torch import load_file
from transformers import TrainerCallback

from mctsep.train.checkpoints import inputs_digest, open_checkpoints
from mctsep.train.dpo import train_dpo
from mctsep.train.sft import train_sft
from tests.train.conftest import dpo_rows, sft_rows, tiny_config

WEIGHTS = "adapter_model.safetensors"


class _KillAfter(TrainerCallback):
    """Raises as a kill would, once the Trainer has finished step ``step`` (and saved it)."""

    def __init__(self, step: int) -> None:
        self.step = step

    def on_save(self, args, state, control, **kwargs):
        if state.global_step >= self.step:
            raise KeyboardInterrupt


def _checkpoint_folders(parent: Path) -> list[Path]:
    return sorted(parent.glob(".*.checkpoints-*"))


def _same_weights(a: Path, b: Path) -> bool:
    left, right = load_file(a / WEIGHTS), load_file(b / WEIGHTS)
    return left.keys() == right.keys() and all(
        (left[k].float() - right[k].float()).abs().max().item() < 1e-6 for k in left)


def test_a_killed_sft_resumes_from_its_checkpoint_and_ends_as_an_unbroken_one(
    base_model: Path, tmp_path: Path
) -> None:
    config = tiny_config(max_steps=4, checkpoint_steps=2)
    unbroken = train_sft(base_model, sft_rows(), tmp_path / "unbroken" / "sft", config)

    out = tmp_path / "killed" / "sft"
    with pytest.raises(KeyboardInterrupt):
        train_sft(base_model, sft_rows(), out, config, callbacks=[_KillAfter(2)])
    assert not out.exists()
    (kept,) = _checkpoint_folders(out.parent)
    assert (kept / "checkpoint-2" / "trainer_state.json").exists()

    resumed = train_sft(base_model, sft_rows(), out, config)
    assert resumed.steps == 4 and len(resumed.losses) == 4  # the log carries steps 1-2 too
    assert resumed.losses[:2] == unbroken.losses[:2]
    assert _same_weights(out, tmp_path / "unbroken" / "sft")
    assert _checkpoint_folders(out.parent) == []  # done: the checkpoints are gone


def test_a_killed_dpo_resumes_to_the_unbroken_adapter(base_model: Path, tmp_path: Path) -> None:
    config = tiny_config(max_steps=4, checkpoint_steps=2)
    train_dpo(base_model, dpo_rows(), tmp_path / "unbroken" / "dpo", config)
    out = tmp_path / "killed" / "dpo"
    with pytest.raises(KeyboardInterrupt):
        train_dpo(base_model, dpo_rows(), out, config, callbacks=[_KillAfter(2)])
    assert len(_checkpoint_folders(out.parent)) == 1
    train_dpo(base_model, dpo_rows(), out, config)
    assert _same_weights(out, tmp_path / "unbroken" / "dpo")
    assert _checkpoint_folders(out.parent) == []


def test_a_checkpoint_of_other_rows_or_settings_is_deleted_not_resumed(tmp_path: Path) -> None:
    rows, config = sft_rows(), tiny_config(max_steps=4)
    digest = inputs_digest(rows, config, stage="sft", base="b", adapter=None)
    assert digest == inputs_digest(rows, tiny_config(max_steps=4, checkpoint_steps=9),
                                   stage="sft", base="b", adapter=None)  # how, not what
    assert digest != inputs_digest(rows[:-1], config, stage="sft", base="b", adapter=None)
    assert digest != inputs_digest(rows, tiny_config(max_steps=5), stage="sft", base="b",
                                   adapter=None)
    old = open_checkpoints(tmp_path / "sft", "0" * 16).folder
    (old / "checkpoint-2").mkdir(parents=True)
    (old / "checkpoint-2" / "trainer_state.json").write_text("{}")
    assert open_checkpoints(tmp_path / "sft", "0" * 16).resume_from == str(old / "checkpoint-2")
    fresh = open_checkpoints(tmp_path / "sft", digest)
    assert fresh.resume_from is None and not old.exists()


def test_a_half_written_checkpoint_is_dropped_for_the_last_complete_one(tmp_path: Path) -> None:
    folder = open_checkpoints(tmp_path / "sft", "1" * 16).folder
    for step, complete in ((2, True), (4, False)):  # killed while saving step 4
        (folder / f"checkpoint-{step}").mkdir(parents=True)
        if complete:
            (folder / f"checkpoint-{step}" / "trainer_state.json").write_text("{}")
    assert open_checkpoints(tmp_path / "sft", "1" * 16).resume_from == str(folder / "checkpoint-2")
    assert not (folder / "checkpoint-4").exists()


def test_a_stage_that_fails_before_its_first_save_leaves_nothing(
    base_model: Path, tmp_path: Path
) -> None:
    class Boom(TrainerCallback):
        def on_step_end(self, args, state, control, **kwargs):
            raise RuntimeError("killed before any checkpoint")

    with pytest.raises(RuntimeError, match="killed"):
        train_sft(base_model, sft_rows(), tmp_path / "sft",
                  tiny_config(max_steps=4, checkpoint_steps=2), callbacks=[Boom()])
    assert list(tmp_path.iterdir()) == []


class _KillAtEnd(TrainerCallback):
    """Raises as a kill would once the last step is done, before the adapter is saved."""

    def on_train_end(self, args, state, control, **kwargs):
        raise KeyboardInterrupt


def test_a_sft_killed_after_its_last_step_ends_as_an_unbroken_one(
    base_model: Path, tmp_path: Path
) -> None:
    """Two rows a step over six rows is three steps an epoch, so the last step (4) falls inside
    the second epoch. A Trainer resumed from a checkpoint of its last step trains one step more
    (its on_train_begin clears the restored should_training_stop; found by
    tests/reliability/test_kill_and_resume.py with checkpoints on), so none is kept of the last
    step: the stage resumes from step 2 and trains steps 3 and 4 again."""
    config = tiny_config(batch_size=2, max_steps=4, checkpoint_steps=2)
    train_sft(base_model, sft_rows(), tmp_path / "unbroken" / "sft", config)
    out = tmp_path / "killed" / "sft"
    with pytest.raises(KeyboardInterrupt):
        train_sft(base_model, sft_rows(), out, config, callbacks=[_KillAtEnd()])
    (kept,) = _checkpoint_folders(out.parent)
    assert [p.name for p in kept.glob("checkpoint-*")] == ["checkpoint-2"]
    resumed = train_sft(base_model, sft_rows(), out, config)
    assert resumed.steps == 4
    assert _same_weights(out, tmp_path / "unbroken" / "sft")
