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

A vision-language policy (``policy.backend: vlm``) answers the paper's JSON, so its rows are
TRL's vision formats: the prompt is ``policy.multimodal``'s conversation for the state (the
selective representation: the current frame only, earlier steps as the notes written there;
``full``: every frame), each frame an ``{"type": "image"}`` placeholder filled, in order, from
the row's ``"images"``; the completion (SFT) and ``chosen`` / ``rejected`` (DPO) are the replies
``{"what_you_see": note, "action": a}``, the note being the one written in that state (by the
search's policy, or the expert's description: ``train.expert``). One row per step, always: the
frame moves with the state, so no conversation is the prompt of more than one step. Frames are
PNG files named by content (``core.frames.FrameStore``); ``"images"`` holds their paths,
absolute in memory and relative to the file in JSONL (``write_jsonl`` / ``read_jsonl``), so a
run folder moves as a whole; the trainers load them as PIL images (``train.vision``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from mctsep.config import PolicyConfig
from mctsep.config.schema import JSON_REPLY_BACKENDS
from mctsep.core import files
from mctsep.core.atomic import atomic_open
from mctsep.core.errors import TrainError
from mctsep.core.frames import FrameStore
from mctsep.core.state import State
from mctsep.policy.multimodal import config_messages, reply_text
from mctsep.policy.prompts import SYSTEM_PROMPT, messages
from mctsep.search.extract import Preference, Trajectory

IMAGES = "images"  # TRL's column of a vision row's images, in placeholder order


def _assistant(text: str) -> list[dict[str, str]]:
    return [{"role": "assistant", "content": text}]


Prompt = Callable[[State, Sequence[str] | None], list[dict[str, Any]]]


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


def json_replies(policy: PolicyConfig) -> bool:
    """Whether ``policy`` answers the paper's JSON (a vision-language policy): its rows are
    vision rows (module docstring)."""
    return policy.backend in JSON_REPLY_BACKENDS


class TextRows:
    """Prompts and replies of a policy that answers with the action alone."""

    def __init__(self, policy: PolicyConfig) -> None:
        self.render = prompter(policy)

    def prompt(self, state: State, candidates: Sequence[str] | None) -> dict[str, Any]:
        return {"prompt": self.render(state, candidates)}

    def reply(self, note: str | None, action: str) -> list[dict[str, str]]:
        return _assistant(action)


class VisionRows:
    """Prompts and replies of a JSON-answering policy, its frames written to ``frames``."""

    def __init__(self, policy: PolicyConfig, frames: FrameStore | None) -> None:
        self.policy = policy
        self.frames = frames

    def prompt(self, state: State, candidates: Sequence[str] | None) -> dict[str, Any]:
        """``{"prompt": [...], "images": [...]}``: the policy's conversation, its frames as
        placeholders and their files."""
        images: list[str] = []
        turns = []
        for turn in config_messages(self.policy, state, candidates):
            content = turn["content"]
            if turn["role"] == "user":
                content = [self._placeholder(part, images) for part in content]
            turns.append({**turn, "content": content})
        return {"prompt": turns, IMAGES: images}

    def _placeholder(self, part: dict[str, Any], images: list[str]) -> dict[str, Any]:
        if part["type"] != "image":
            return part
        if self.frames is None:
            raise TrainError("a state with frames needs a frames folder for its rows "
                             "(train.datasets: pass a FrameStore)")
        images.append(str(self.frames.put(part["image"]).absolute()))
        return {"type": "image"}

    def reply(self, note: str | None, action: str) -> list[dict[str, str]]:
        return _assistant(reply_text(note, action))


def row_renderer(policy: PolicyConfig, frames: FrameStore | None = None) -> TextRows | VisionRows:
    return VisionRows(policy, frames) if json_replies(policy) else TextRows(policy)


def sft_rows(
    trajectories: Iterable[Trajectory], policy: PolicyConfig, frames: FrameStore | None = None
) -> list[dict[str, Any]]:
    """SFT rows for trajectories; a (task, action prefix) seen twice yields one row. States
    with frames write them to ``frames`` (vision rows: module docstring)."""
    rows: list[dict[str, Any]] = []
    seen: set[tuple[str, tuple[str, ...]]] = set()
    render = row_renderer(policy, frames)
    whole = isinstance(render, TextRows) and not policy.list_candidates and \
        policy.history_tokens is None
    for traj in trajectories:
        if whole:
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
            rows.append(
                {
                    **render.prompt(traj.state.upto(t), traj.candidates[t]),
                    "completion": render.reply(traj.state.note_at(t), prefix[-1]),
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


def dpo_rows(
    pairs: Iterable[Preference], policy: PolicyConfig, frames: FrameStore | None = None
) -> list[dict[str, Any]]:
    """DPO rows for preference pairs (vision rows for a JSON-answering policy: both replies
    carry the note written in the pair's state)."""
    rows = []
    render = row_renderer(policy, frames)
    for p in pairs:
        rows.append(
            {
                **render.prompt(p.state, p.candidates),
                "chosen": render.reply(p.note, p.chosen),
                "rejected": render.reply(p.note, p.rejected),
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
    """Atomic JSONL write; returns the number of rows. A row's image paths are written
    relative to the file's folder."""
    count = 0
    folder = Path(path).parent.absolute()
    with atomic_open(path) as fh:
        for row in rows:
            if IMAGES in row:
                row = {**row, IMAGES: [Path(os.path.relpath(Path(p).absolute(), folder))
                                       .as_posix() for p in row[IMAGES]]}
            fh.write(json.dumps(row, ensure_ascii=False) + "\n")
            count += 1
    return count


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Rows of a JSON-lines file; ``.gz`` files too (archived results are kept compressed).
    A damaged line is a ``DataError`` naming the file and line. Image paths come back
    absolute (resolved against the file's folder)."""
    rows = files.read_jsonl(Path(path))
    folder = Path(path).parent.absolute()
    for row in rows:
        if isinstance(row.get(IMAGES), list):
            row[IMAGES] = [os.path.normpath(folder / p) for p in row[IMAGES]]
    return rows
