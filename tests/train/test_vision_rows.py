"""A vision-language policy's training rows: TRL's vision formats whose prompts are the policy's
own (token for token, as TRL's collators tokenise them), frames as PNG files named relative to
the JSONL file, expert notes from the environment's description, P's replies with the note."""

from __future__ import annotations

import json

import pytest

from mctsep.config import PolicyConfig
from mctsep.core.frames import FrameStore, frame_sha
from mctsep.envs.babyai import BabyAITasks
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.policy.backends.vlm.policy import VLMPolicy
from mctsep.policy.multimodal import MULTIMODAL_SYSTEM_PROMPT, reply_text
from mctsep.search.extract import Preference
from mctsep.train import vision
from mctsep.train.datasets import dpo_rows, read_jsonl, sft_rows, write_jsonl
from mctsep.train.expert import NOTE_JOIN, expert_data, seen_note


@pytest.fixture(scope="module")
def expert():
    """The bot's winning plans on two BabyAI train tasks, played with frames."""
    data = expert_data(BabyAIEnv(max_steps=30, mode="visual"), BabyAITasks().tasks("train")[:2])
    assert len(data.trajectories) == 2
    return data.trajectories


def vlm_policy(folder, **kwargs) -> PolicyConfig:
    return PolicyConfig(backend="vlm", model=str(folder), **kwargs)


def test_expert_states_carry_the_frames_and_what_the_expert_saw(expert) -> None:
    replay = BabyAIEnv(max_steps=30, mode="visual")
    for traj in expert:
        state = traj.state
        assert len(state.frames) == state.depth + 1 and len(state.notes) == state.depth
        replay.reset(traj.task)
        for i, action in enumerate(traj.actions):
            # the note with action i is the description of the view it was taken in
            assert state.notes[i] == NOTE_JOIN.join(replay.description()) == seen_note(replay)
            assert frame_sha(state.frame_at(i)) == frame_sha(replay.frame())
            replay.step(action)
    text = expert_data(BabyAIEnv(max_steps=30), BabyAITasks().tasks("train")[:1]).trajectories
    assert text[0].state.frames == () and text[0].state.notes == ()


@pytest.mark.parametrize("representation", ["selective", "full"])
def test_sft_rows_are_the_prompts_the_policy_sees(tiny_vlm, expert, tmp_path,
                                                  representation) -> None:
    from trl.trainer.sft_trainer import DataCollatorForVisionLanguageModeling

    policy = vlm_policy(tiny_vlm, state_representation=representation)
    rows = sft_rows(expert[:1], policy, FrameStore(tmp_path / "frames"))
    write_jsonl(tmp_path / "sft.jsonl", rows)
    stored = [json.loads(line) for line in (tmp_path / "sft.jsonl").read_text().splitlines()]
    assert all(p.startswith("frames/") for row in stored for p in row["images"])
    rows = read_jsonl(tmp_path / "sft.jsonl")
    renderer = VLMPolicy.renderer(policy)
    collate = DataCollatorForVisionLanguageModeling(vision.load_processor(tiny_vlm),
                                                    completion_only_loss=True)
    traj = expert[0]
    assert len(rows) == traj.state.depth
    for t, row in enumerate(rows):
        state = traj.state.upto(t)
        assert len(row["images"]) == (1 if representation == "selective" else t + 1)
        assert row["images"][-1].endswith(f"{frame_sha(state.frame)}.png")
        assert row["prompt"][0]["content"][0]["text"] == MULTIMODAL_SYSTEM_PROMPT
        assert row["completion"] == [{"role": "assistant",
                                      "content": reply_text(traj.state.notes[t], traj.actions[t])}]
        keys = ("prompt", "completion", "images")
        batch = collate([vision.vision_dataset([{k: row[k] for k in keys}])[0]])
        ids, labels = batch["input_ids"][0].tolist(), batch["labels"][0].tolist()
        prompt = renderer.prompt(state, traj.candidates[t], reply=True)
        full = [*renderer.prompt(state, traj.candidates[t], reply=True,
                                 note=traj.state.notes[t]).ids,
                *renderer.continuation_ids(traj.actions[t])]
        # TRL's tokens are the policy's (its reply is scored after the note: prior()), with
        # the chat template's newline after the end of turn as the only extra token
        assert ids[: len(full)] == full and len(ids) == len(full) + 1
        start = len(renderer.prompt(state, traj.candidates[t]).ids)
        assert labels[:start] == [-100] * start and labels[start] == prompt.ids[start]
        assert batch["pixel_values"].shape[0] == 64 * len(row["images"])


def test_dpo_rows_reply_with_the_states_note(tiny_vlm, expert, tmp_path) -> None:
    traj = expert[0]
    state = traj.state.upto(1)
    pair = Preference(traj.task, state, traj.candidates[1], traj.actions[1], "turn left", 1.0,
                      0.0, 3, 1, 1, note="You see a red ball 2 steps forward")
    (row,) = dpo_rows([pair], vlm_policy(tiny_vlm), FrameStore(tmp_path / "frames"))
    assert row["chosen"][0]["content"] == reply_text(pair.note, pair.chosen)
    assert row["rejected"][0]["content"] == reply_text(pair.note, "turn left")
    assert json.loads(row["rejected"][0]["content"]) == {
        "what_you_see": "You see a red ball 2 steps forward", "action": "turn left"}
    assert row["images"] == [str(tmp_path / "frames" / f"{frame_sha(state.frame)}.png")]
    placeholders = [p for m in row["prompt"] for p in m["content"] if p["type"] == "image"]
    assert placeholders == [{"type": "image"}]


def test_a_text_policys_rows_have_no_images(expert) -> None:
    rows = sft_rows(expert[:1], PolicyConfig())
    assert rows and all("images" not in r and isinstance(r["prompt"][-1]["content"], str)
                        for r in rows)
    assert rows[0]["completion"] == [{"role": "assistant", "content": expert[0].actions[0]}]


def test_long_rows_drop_their_oldest_turns_with_the_frames_in_them(tiny_vlm, expert,
                                                                   tmp_path) -> None:
    from mctsep.config import TrainConfig

    policy = vlm_policy(tiny_vlm, state_representation="full")
    rows = [r for r in sft_rows(expert[:1], policy, FrameStore(tmp_path / "f")) if r["step"] >= 3]
    processor = vision.load_processor(tiny_vlm)
    length = vision.VisionLength(processor, ["completion"])
    sizes = [length(vision.attach_images(r)["prompt"], r) for r in rows]
    limit = min(sizes) - 1
    fitted, stats = vision.fit_vision_rows(rows, processor, TrainConfig(max_length=limit),
                                           "SFT", ["completion"])
    assert stats.trimmed == len(rows) == len(fitted)
    for old, new in zip(rows, fitted, strict=True):
        assert len(new["images"]) < len(old["images"])
        assert new["images"][-1] == old["images"][-1]  # the current frame stays
        assert new["images"][0] == old["images"][0]  # so does the first observation's
        placeholders = [p for m in new["prompt"] if isinstance(m["content"], list)
                        for p in m["content"] if p["type"] == "image"]
        assert placeholders == [{"type": "image"}] * len(new["images"])
        assert length(vision.attach_images(new)["prompt"], new) <= limit
