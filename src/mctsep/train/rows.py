"""Training rows: shape checks, token counts, and fitting long rows into max_length.

Written here because TRL validates rows late, with stack traces, and its only truncation keeps the
start of a sequence, which for our rows cuts off the very action being trained: we drop the
oldest history turns instead (``train.long_rows``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from transformers import PreTrainedTokenizerBase

from mctsep.config import TrainConfig
from mctsep.core.errors import TrainError

log = logging.getLogger(__name__)

Message = dict[str, Any]  # {"role", "content"}: a string, or (vision rows) a list of parts
_ROLES = {"system", "user", "assistant"}


@dataclass
class RowStats:
    total: int = 0
    trimmed: int = 0  # prompt history shortened to fit max_length
    dropped: int = 0  # too long even without history, or long_rows="drop"
    longest: int = 0  # tokens of the longest row kept
    # per row source (expert / tree / rollout; P rows: "pair"): rows, trimmed, dropped. Dropping
    # long rows biases B toward short trajectories: the training log shows by how much.
    by_source: dict[str, dict[str, int]] = field(default_factory=dict)

    def count(self, row: dict[str, Any], outcome: str) -> None:
        """Tally ``row`` under its source: outcome "kept", "trimmed" or "dropped"."""
        tally = self.by_source.setdefault(str(row.get("source", "pair")),
                                          {"rows": 0, "trimmed": 0, "dropped": 0})
        tally["rows"] += 1
        if outcome != "kept":
            tally[outcome] += 1


def _is_part(part: Any) -> bool:
    """A vision row's content part: text, or an image placeholder (with its path attached)."""
    if not isinstance(part, dict):
        return False
    if part.get("type") == "text":
        return isinstance(part.get("text"), str)
    return part.get("type") == "image"


def _content_ok(content: Any) -> bool:
    return isinstance(content, str) or (
        isinstance(content, list) and bool(content) and all(_is_part(p) for p in content))


def check_messages(value: Any, where: str, *, assistant_only: bool = False) -> list[Message]:
    if not isinstance(value, list) or not value:
        raise TrainError(f"{where} must be a non-empty list of chat messages")
    for i, msg in enumerate(value):
        if (
            not isinstance(msg, dict)
            or msg.get("role") not in _ROLES
            or not _content_ok(msg.get("content"))
        ):
            raise TrainError(
                f"{where}[{i}] must be {{'role': system|user|assistant, 'content': str or "
                f"[parts]}}, got {str(msg)[:80]}"
            )
        if assistant_only and msg["role"] != "assistant":
            raise TrainError(f"{where}[{i}] must be an assistant message, got role {msg['role']}")
    return [{"role": m["role"], "content": m["content"]} for m in value]


def require_rows(rows: Sequence[Any], kind: str) -> None:
    if not isinstance(rows, Sequence) or isinstance(rows, str | bytes):
        raise TrainError(f"{kind} rows must be a list of dicts, got {type(rows).__name__}")
    if not rows:
        raise TrainError(f"no {kind} rows to train on (the dataset is empty)")
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise TrainError(f"{kind} row {i} is a {type(row).__name__}, not a dict")


# -- tokens -------------------------------------------------------------------------------------


def chat_ids(
    tokenizer: PreTrainedTokenizerBase, messages: list[Message], generation_prompt: bool = False
) -> list[int]:
    """Token ids of a conversation, exactly as TRL's dataset preparation computes them."""
    out = tokenizer.apply_chat_template(
        messages, tokenize=True, return_dict=True, add_generation_prompt=generation_prompt
    )
    return list(out["input_ids"])


def common_prefix(a: Sequence[int], b: Sequence[int]) -> int:
    n = 0
    for x, y in zip(a, b, strict=False):
        if x != y:
            break
        n += 1
    return n


def _history_span(prompt: list[Message]) -> tuple[int, int]:
    """[lo, hi) of the (assistant, user) turns between the first user turn and the last turn."""
    first_user = next((i for i, m in enumerate(prompt) if m["role"] == "user"), len(prompt))
    return first_user + 1, len(prompt) - 1


def trim_history(prompt: list[Message]) -> list[Message] | None:
    """The prompt without its oldest (assistant, user) pair, or None when none is left.

    Same layout as ``policy.prompts.messages(..., history_window=N)``: system, first observation
    (it states the goal), the most recent pairs, and the last user turn with the candidates.
    """
    lo, hi = _history_span(prompt)
    if hi - lo < 2 or prompt[lo]["role"] != "assistant":
        return None
    return prompt[:lo] + prompt[lo + 2 :]


def fit_prompt_rows(
    rows: list[dict[str, Any]],
    length: Callable[[list[Message], dict[str, Any]], int],  # tokens of the row with a prompt
    config: TrainConfig,
    kind: str,
) -> tuple[list[dict[str, Any]], RowStats]:
    """Rows whose longest sequence fits config.max_length, per config.long_rows."""
    stats = RowStats(total=len(rows))
    kept = []
    for i, row in enumerate(rows):
        prompt = row["prompt"]
        n = length(prompt, row)
        if n > config.max_length:
            if config.long_rows == "error":
                raise TrainError(
                    f"{kind} row {i} has {n} tokens, more than train.max_length="
                    f"{config.max_length} (set train.long_rows to trim_history or drop, or raise "
                    f"max_length)"
                )
            if config.long_rows == "trim_history":
                while n > config.max_length and (shorter := trim_history(prompt)) is not None:
                    prompt = shorter
                    n = length(prompt, row)
            if n > config.max_length:
                stats.dropped += 1
                stats.count(row, "dropped")
                continue
            stats.trimmed += 1
            stats.count(row, "trimmed")
            row = {**row, "prompt": prompt}
        else:
            stats.count(row, "kept")
        stats.longest = max(stats.longest, n)
        kept.append(row)
    report_fit(stats, config, kind)
    return kept, stats


def report_fit(stats: RowStats, config: TrainConfig, kind: str) -> None:
    if stats.trimmed or stats.dropped:
        per_source = ", ".join(
            f"{source}: {t['trimmed']} trimmed, {t['dropped']} dropped of {t['rows']}"
            for source, t in sorted(stats.by_source.items()) if t["trimmed"] or t["dropped"])
        log.warning(
            "%s: %d of %d rows exceed max_length=%d: %d trimmed (oldest history turns removed), "
            "%d dropped (%s)",
            kind,
            stats.trimmed + stats.dropped,
            stats.total,
            config.max_length,
            stats.trimmed,
            stats.dropped,
            per_source,
        )
    if stats.dropped == stats.total:
        raise TrainError(
            f"every {kind} row is longer than train.max_length={config.max_length} tokens: "
            f"raise max_length"
        )
