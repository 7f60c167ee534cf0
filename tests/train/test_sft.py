"""SFT on the tiny Llama: it learns, writes a complete adapter or nothing, rejects bad rows."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from transformers import TrainerCallback

from mctsep.core.errors import TrainError
from mctsep.train.output import LOG_FILE
from mctsep.train.sft import tokenize_conversation, train_sft
from tests.policy.helpers import TRAJECTORY
from tests.train.conftest import sft_rows, tiny_config


def _leftovers(folder: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


def test_sft_loss_falls_and_adapter_is_complete(base_model, tmp_path):
    out = tmp_path / "sft"
    result = train_sft(base_model, sft_rows(), out, tiny_config(max_steps=8))
    # the same 6 rows every step (one batch): the loss must fall, step after step
    assert len(result.losses) == 8
    assert result.losses[-1] < result.losses[0] - 1.0
    assert all(b < a for a, b in zip(result.losses, result.losses[1:], strict=False))
    names = {p.name for p in out.iterdir()}
    assert {"adapter_model.safetensors", "adapter_config.json", LOG_FILE} <= names
    assert not any(n.startswith(".") for n in names)  # no .work, no checkpoints
    assert not any(p.name.startswith("checkpoint") for p in out.rglob("*"))
    assert _leftovers(tmp_path, {"sft"}) == []  # no staging folder left next to it
    log = json.loads((out / LOG_FILE).read_text())
    assert log["stage"] == "sft" and log["global_step"] == 8
    assert [e["loss"] for e in log["log_history"] if "loss" in e] == result.losses
    config = json.loads((out / "adapter_config.json").read_text())
    assert config["r"] == 16 and config["peft_type"] == "LORA"
    linear = {name.rsplit(".", 1)[-1] for name in config["target_modules"]}
    assert linear == {"q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj"}


def test_sft_continues_an_adapter(base_model, tmp_path):
    first = train_sft(base_model, sft_rows(), tmp_path / "a", tiny_config(max_steps=3))
    second = train_sft(
        base_model, sft_rows(), tmp_path / "b", tiny_config(max_steps=3), adapter=first.adapter
    )
    # it starts where the first run ended, not from the base model's loss
    assert second.losses[0] < first.losses[0] - 0.5
    assert json.loads((tmp_path / "b" / LOG_FILE).read_text())["init_adapter"] == str(first.adapter)


def test_messages_rows_label_only_assistant_turns(tiny_tokenizer):
    convo = [{"role": "system", "content": "sys"}, {"role": "user", "content": "o0"}]
    for action, observation in TRAJECTORY[:3]:
        convo.append({"role": "assistant", "content": action})
        convo.append({"role": "user", "content": observation})
    convo.append({"role": "assistant", "content": "use desklamp 1"})
    encoded = tokenize_conversation(tiny_tokenizer, convo)
    labelled = [t for t in encoded["labels"] if t != -100]
    text = tiny_tokenizer.decode(labelled)
    targets = [a for a, _ in TRAJECTORY[:3]] + ["use desklamp 1"]
    assert text == "".join(f"{a}<|im_end|>\n" for a in targets)


def test_sft_on_messages_rows(base_model, tmp_path):
    rows = [{"messages": r["prompt"] + r["completion"], "task": "t"} for r in sft_rows()]
    result = train_sft(base_model, rows, tmp_path / "m", tiny_config(max_steps=4))
    assert result.losses[-1] < result.losses[0]


class _Boom(TrainerCallback):
    def on_step_end(self, args, state, control, **kwargs):
        raise RuntimeError("killed mid-training")


def test_failure_leaves_nothing_half_written(base_model, tmp_path):
    out = tmp_path / "sft"
    with pytest.raises(RuntimeError, match="killed"):
        train_sft(base_model, sft_rows(), out, tiny_config(max_steps=3), callbacks=[_Boom()])
    assert not out.exists()
    assert _leftovers(tmp_path, set()) == []
    # an existing adapter survives a failed retrain untouched
    train_sft(base_model, sft_rows(), out, tiny_config(max_steps=1))
    before = (out / "adapter_model.safetensors").read_bytes()
    with pytest.raises(RuntimeError, match="killed"):
        train_sft(base_model, sft_rows(), out, tiny_config(max_steps=3), callbacks=[_Boom()])
    assert (out / "adapter_model.safetensors").read_bytes() == before
    assert _leftovers(tmp_path, {"sft"}) == []


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ([], "empty"),
        ([{"text": "hello"}], "expected 'prompt' \\+ 'completion' or 'messages'"),
        ([{"prompt": "plain text", "completion": "x"}], "list of chat messages"),
        ([{"prompt": [{"role": "user", "content": "o"}],
           "completion": [{"role": "user", "content": "a"}]}], "must be an assistant message"),
        ([{"messages": [{"role": "user", "content": "o"}]}], "no assistant turn"),
        ([sft_rows()[0], {"messages": sft_rows()[0]["prompt"] + sft_rows()[0]["completion"]}],
         "mix"),
        ("not rows", "list of dicts"),
    ],
)
def test_bad_rows_are_one_line_errors(base_model, tmp_path, rows, message):
    with pytest.raises(TrainError, match=message) as info:
        train_sft(base_model, rows, tmp_path / "x", tiny_config())
    assert "\n" not in str(info.value)
    assert not (tmp_path / "x").exists()


def test_missing_base_model(tmp_path):
    with pytest.raises(TrainError, match="model folder not found") as info:
        train_sft(tmp_path / "nowhere", sft_rows(), tmp_path / "x", tiny_config())
    assert "\n" not in str(info.value)


def test_bad_adapter(base_model, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(TrainError, match="not a PEFT adapter folder"):
        train_sft(base_model, sft_rows(), tmp_path / "x", tiny_config(), adapter=tmp_path / "empty")
