"""B, P and expert trajectories as TRL-format rows, rendered by the policy's own prompt renderer.

Row formats (both standard TRL conversational formats):

- SFT, one row per step: ``{"prompt": messages(s_{t-1}, candidates), "completion": [assistant
  a_t]}``. The prompt is exactly what the policy sees when it acts in s_{t-1}, candidate list in
  the last user turn included, so TRL's completion-only loss trains the action given the very
  prompt inference uses. (A single ``{"messages": [...]}`` row per trajectory would train every
  action against a history whose earlier turns never show their candidate lists, unlike the
  prompts at inference.) With ``list_candidates=False`` the prompts of successive steps extend
  each other, and one ``{"messages": [...]}`` row per trajectory is exact, so that is written
  (unless ``history_tokens`` is set: then the window slides, and rows are per step).
- DPO: ``{"prompt": messages(s_{t-1}, candidates), "chosen": [assistant a_w], "rejected":
  [assistant a_l]}``.

Every row also carries ``task`` (the task id: a game path relative to ALFWORLD_DATA, or a
generated task's id), ``actions`` (the plain action list from the episode's start up to and
including the row's action) and numbers for inspection, so any tool can replay it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from mctsep.config import PolicyConfig
from mctsep.core import files
from mctsep.core.atomic import atomic_open
from mctsep.core.state import State
from mctsep.policy.prompts import SYSTEM_PROMPT, messages
from mctsep.search.extract import Preference, Trajectory


def _assistant(text: str) -> list[dict[str, str]]:
    return [{"role": "assistant", "content": text}]


Prompt = Callable[[State, Sequence[str] | None], list[dict[str, str]]]


def system_prompt_of(policy: PolicyConfig) -> str:
    """``policy.system_prompt``, or the paper's where it was left to the environment."""
    return policy.system_prompt or SYSTEM_PROMPT


def prompter(policy: PolicyConfig) -> Prompt:
    """How rows render a state's prompt: as the policy does. With ``policy.history_tokens``
    the budget is counted in the model's tokens, so the model's renderer (its tokenizer)
    renders the rows; without, the plain message layout is the renderer's own."""
    if policy.history_tokens is not None:
        from mctsep.policy.factory import prompt_renderer

        return prompt_renderer(policy).messages

    def plain(state: State, candidates: Sequence[str] | None) -> list[dict[str, str]]:
        listed = candidates if policy.list_candidates else None
        return messages(state, listed, history_window=policy.history_window,
                        system_prompt=system_prompt_of(policy))

    return plain


def sft_rows(trajectories: Iterable[Trajectory], policy: PolicyConfig) -> list[dict[str, Any]]:
    """SFT rows for trajectories; a (task, action prefix) seen twice yields one row."""
    rows: list[dict[str, Any]] = []
    seen: set[tuple[str, tuple[str, ...]]] = set()
    prompt = prompter(policy)
    for traj in trajectories:
        if not policy.list_candidates and policy.history_tokens is None:
            key = (traj.task.id, traj.actions)
            if key not in seen:
                seen.add(key)
                rows.append(
                    {
                        "messages": _conversation(traj, policy),
                        "task": traj.task.id,
                        "actions": list(traj.actions),
                        "source": traj.source,
                    }
                )
            continue
        for t in range(len(traj.actions)):
            prefix = traj.actions[: t + 1]
            key = (traj.task.id, prefix)
            if key in seen:
                continue
            seen.add(key)
            before = State(traj.state.goal, traj.state.observation, traj.state.history[:t])
            rows.append(
                {
                    "prompt": prompt(before, traj.candidates[t]),
                    "completion": _assistant(prefix[-1]),
                    "task": traj.task.id,
                    "actions": list(prefix),
                    "step": t,
                    "source": traj.source,
                }
            )
    return rows


def _conversation(traj: Trajectory, policy: PolicyConfig) -> list[dict[str, str]]:
    """system, user o_0, assistant a_1, user o_1, ..., assistant a_T (the last observation off)."""
    before_last = State(traj.state.goal, traj.state.observation, traj.state.history[:-1])
    convo = messages(before_last, None, history_window=policy.history_window,
                     system_prompt=system_prompt_of(policy))
    return convo + _assistant(traj.actions[-1])


def dpo_rows(pairs: Iterable[Preference], policy: PolicyConfig) -> list[dict[str, Any]]:
    rows = []
    prompt = prompter(policy)
    for p in pairs:
        rows.append(
            {
                "prompt": prompt(p.state, p.candidates),
                "chosen": _assistant(p.chosen),
                "rejected": _assistant(p.rejected),
                "task": p.task.id,
                "actions": list(p.state.actions),
                "q_chosen": p.q_chosen,
                "q_rejected": p.q_rejected,
                "n_chosen": p.n_chosen,
                "n_rejected": p.n_rejected,
                "horizon": p.horizon,
                "outcome_chosen": p.outcome_chosen,
                "outcome_rejected": p.outcome_rejected,
            }
        )
    return rows


def write_jsonl(path: Path, rows: Iterable[dict[str, Any]]) -> int:
    """Atomic JSONL write; returns the number of rows."""
    count = 0
    with atomic_open(path) as fh:
        for row in rows:
            fh.write(json.dumps(row, ensure_ascii=False) + "\n")
            count += 1
    return count


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Rows of a JSON-lines file; ``.gz`` files too (archived results are kept compressed).
    A damaged line is a ``DataError`` naming the file and line."""
    return files.read_jsonl(Path(path))
