"""Rows longer than max_length: trimmed from the oldest history, dropped, or an error."""

from __future__ import annotations

import pytest

from mctsep.core.errors import TrainError
from mctsep.policy.prompts import messages
from mctsep.train.rows import chat_ids, fit_prompt_rows
from mctsep.train.sft import train_sft
from tests.policy.helpers import CANDIDATES, TRAJECTORY, states
from tests.train.conftest import sft_rows, tiny_config


def long_row() -> dict:
    state = states()[-1]
    for action, observation in TRAJECTORY * 3:  # 24 (action, observation) pairs
        state = state.child(action, observation)
    return {
        "prompt": messages(state, CANDIDATES),
        "completion": [{"role": "assistant", "content": "use desklamp 1"}],
        "task": "t",
    }


def _length(tokenizer):
    return lambda prompt, row: len(chat_ids(tokenizer, prompt + row["completion"]))


def test_trim_keeps_goal_recent_turns_and_action(tiny_tokenizer):
    row = long_row()
    full = _length(tiny_tokenizer)(row["prompt"], row)
    config = tiny_config(max_length=full // 2)
    kept, stats = fit_prompt_rows([row], _length(tiny_tokenizer), config, "SFT")
    assert (stats.trimmed, stats.dropped) == (1, 0)
    assert stats.by_source == {"pair": {"rows": 1, "trimmed": 1, "dropped": 0}}
    prompt = kept[0]["prompt"]
    assert stats.longest == _length(tiny_tokenizer)(prompt, row) <= config.max_length
    assert prompt[:2] == row["prompt"][:2]  # system prompt, first observation (goal)
    assert prompt[-3:] == row["prompt"][-3:]  # most recent turns, candidate list last
    pairs = (len(prompt) - 2) // 2
    assert [m["role"] for m in prompt[1:]] == ["user"] + ["assistant", "user"] * pairs
    assert kept[0]["completion"] == row["completion"]  # the action is never cut


def test_drop_and_error_modes(tiny_tokenizer):
    rows = [long_row(), sft_rows()[0]]
    short = _length(tiny_tokenizer)(rows[1]["prompt"], rows[1])
    kept, stats = fit_prompt_rows(
        rows, _length(tiny_tokenizer), tiny_config(max_length=short, long_rows="drop"), "SFT"
    )
    assert (len(kept), stats.dropped, stats.trimmed) == (1, 1, 0)
    # per source: the long row (no source: a P row) dropped, the expert row kept
    assert stats.by_source == {"pair": {"rows": 1, "trimmed": 0, "dropped": 1},
                               "expert": {"rows": 1, "trimmed": 0, "dropped": 0}}
    with pytest.raises(TrainError, match="row 0 has .* tokens"):
        fit_prompt_rows(
            rows, _length(tiny_tokenizer), tiny_config(max_length=short, long_rows="error"), "SFT"
        )


def test_row_too_long_without_history_is_dropped(tiny_tokenizer):
    row = sft_rows()[0]  # no history to trim
    with pytest.raises(TrainError, match="every SFT row is longer"):
        fit_prompt_rows([row], _length(tiny_tokenizer), tiny_config(max_length=40), "SFT")


def test_training_on_trimmed_rows(base_model, tmp_path, tiny_tokenizer):
    rows = [long_row(), *sft_rows()[:2]]
    limit = _length(tiny_tokenizer)(rows[0]["prompt"], rows[0]) // 2
    result = train_sft(base_model, rows, tmp_path / "a", tiny_config(max_length=limit, max_steps=2))
    assert result.rows.trimmed == 1 and result.rows.longest <= limit
    assert len(result.losses) == 2


def test_long_messages_row_is_dropped(base_model, tmp_path):
    row = long_row()
    rows = [{"messages": row["prompt"] + row["completion"]}, {"messages": sft_rows()[0]["prompt"]
            + sft_rows()[0]["completion"]}]
    result = train_sft(base_model, rows, tmp_path / "m", tiny_config(max_length=600, max_steps=1))
    assert (result.rows.dropped, result.rows.trimmed) == (1, 0)
