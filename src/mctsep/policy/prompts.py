"""The one place prompts come from: chat messages for training rows, token ids for the model.

Layout (paper, appendix "System Prompts", Text-Only prompt)::

    system     SYSTEM_PROMPT
    user       first observation (for ALFWorld it already holds "Your task is to: ...")
    assistant  a_1
    user       o_1
    ...
    user       o_t  + "\\n\\nCandidate actions:\\n<one per line>"   (last user turn only)
    assistant  <- the reply being scored / generated

Prefix stability. The search scores thousands of states that extend each other, so the token ids
of a state's *prefix* (everything up to and including the content of its last observation, see
:meth:`PromptRenderer.prefix_ids`) must be a prefix of every descendant's ids, token for token.
Tokenising a whole rendered conversation does not guarantee that: a chat template may treat the
final turn specially, inject a date, and BPE may merge across the place where the next turn
starts. So the renderer asks the model's chat template ONCE, with sentinel contents, for the
literal text between turns (the "glue"), and builds ids by concatenating separately tokenised
segments: glue, content, glue, content, ... Everything that depends only on the last turn (the
candidate list, the critic question, the end of the user turn and the generation prompt) comes
after the prefix. Turn contents are stripped of surrounding whitespace, so every segment border
is a pre-token border and the concatenation equals tokenising the chat template's own rendering
of :meth:`PromptRenderer.messages` (tests/policy/test_prompts.py checks both properties). A date
or anything else the template computes is frozen when the renderer is built.

History window. ``history_window=N`` keeps the first observation and the last N (action,
observation) pairs. Once an episode is longer than N, the oldest kept pair changes every step,
so s_{t+1} no longer extends s_t after the first observation: the prefix cache
(``policy/cache.py``) then reuses the longest common prefix (system prompt + first observation)
and re-prefills the window. Leave it None (the default) unless prompts outgrow the model's context.
``history_tokens=N`` keeps, of those, the most recent pairs whose prefix fits in N tokens (system
prompt and first observation are always kept): a budget in the model's own tokens, which the
training rows share (``train.datasets.prompter``), so no training prompt is one the policy would
not see.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Protocol

from mctsep.config import PolicyConfig
from mctsep.core.state import State
from mctsep.policy.base import PolicyError

# Verbatim from the paper's appendix (Text-Only Prompt); the LaTeX itemize became "- " lines.
SYSTEM_PROMPT = (
    "You are an AI robot agent in an interactive environment. Your goal is to accomplish the "
    "given task through a series of actions. Follow these guidelines:\n"
    "- Carefully analyze the task requirements. Break down complex tasks into smaller, manageable "
    "steps and create a mental plan before acting\n"
    "- Be persistent in searching for required objects. When searching for objects, use common "
    "sense to predict likely locations, then systematically explore those areas\n"
    "- For tasks involving multiple objects, keep a mental count of how many you've collected or "
    "placed\n"
    "- Avoid repeating the same action consecutively. If an action doesn't work, explore other "
    "objects or locations\n"
    "- Your response must be exactly one action name chosen strictly from provided candidate "
    "actions"
)

CANDIDATES_HEADER = "Candidate actions:"

# The self-critic's question (default in config.PolicyConfig), appended to the last user turn like
# the candidate list, so the critic reuses the state's cached prefix. Read as P("yes") vs P("no").
CRITIC_QUESTION: str = PolicyConfig.model_fields["critic_question"].default

Message = dict[str, str]

_SENTINELS = tuple(f"\x01mctsep-{name}\x01" for name in ("u1", "a1", "u2", "a2", "u3"))


class ChatTokenizer(Protocol):
    """The part of a transformers tokenizer the renderer uses."""

    all_special_ids: list[int]

    def apply_chat_template(self, conversation: Any, **kwargs: Any) -> Any: ...

    def encode(self, text: str, **kwargs: Any) -> list[int]: ...


def first_user_turn(state: State) -> str:
    """The first observation, with the goal added when the observation does not state it."""
    observation = state.observation.strip()
    goal = state.goal.strip()
    if goal and goal.lower().rstrip(".") not in observation.lower():
        return f"{observation}\n\nYour task is to: {goal}"
    return observation


def windowed_history(state: State, history_window: int | None) -> tuple[tuple[str, str], ...]:
    if history_window is None or len(state.history) <= history_window:
        return state.history
    return state.history[len(state.history) - history_window :]


def last_turn_suffix(candidates: Sequence[str] | None, question: str | None = None) -> str:
    """Text appended to the last user turn: the candidate list and/or a question."""
    parts = []
    if candidates:
        lines = "\n".join(c.strip() for c in candidates)
        parts.append(f"{CANDIDATES_HEADER}\n{lines}")
    if question:
        parts.append(question.strip())
    return "".join(f"\n\n{part}" for part in parts)


def messages(
    state: State,
    candidates: Sequence[str] | None = None,
    *,
    history_window: int | None = None,
    question: str | None = None,
    system_prompt: str = SYSTEM_PROMPT,
    history: Sequence[tuple[str, str]] | None = None,
) -> list[Message]:
    """The conversation for ``state`` in TRL's format (list of {"role", "content"}).

    ``history`` (the (action, observation) pairs to show) overrides ``history_window``: the
    renderer passes the pairs its token budget keeps.

    Pass ``candidates`` to list them in the last user turn (None or empty: no list). A training
    row is ``{"messages": messages(s, c) + [{"role": "assistant", "content": a}]}`` (SFT) or
    ``{"prompt": messages(s, c), "chosen": [assistant a_w], "rejected": [assistant a_l]}`` (DPO).
    """
    turns: list[Message] = [
        {"role": "system", "content": system_prompt.strip()},
        {"role": "user", "content": first_user_turn(state)},
    ]
    shown = windowed_history(state, history_window) if history is None else history
    for action, observation in shown:
        turns.append({"role": "assistant", "content": action.strip()})
        turns.append({"role": "user", "content": observation.strip()})
    turns[-1]["content"] += last_turn_suffix(candidates, question)
    return turns


@dataclass(frozen=True, slots=True)
class Glue:
    """The chat template's token ids between turn contents (``PromptRenderer``)."""

    head: tuple[int, ...]  # system turn + the first user turn's header (+ BOS, if any)
    user_to_assistant: tuple[int, ...]
    assistant_to_user: tuple[int, ...]  # before a user turn that is not the last
    tail: tuple[int, ...]  # end of the last user turn + generation prompt


def _between(text: str, start: str | None, end: str | None) -> str:
    lo = 0 if start is None else text.index(start) + len(start)
    hi = len(text) if end is None else text.index(end, lo)
    return text[lo:hi]


class PromptRenderer:
    """Token ids for states, built from per-turn segments so that children extend parents.

    ``list_candidates`` is the config switch (the paper lists them); callers pass candidates
    either way and the renderer decides whether they appear in the prompt.
    """

    def __init__(
        self,
        tokenizer: ChatTokenizer,
        *,
        history_window: int | None = None,
        list_candidates: bool = True,
        system_prompt: str = SYSTEM_PROMPT,
        history_tokens: int | None = None,
    ) -> None:
        self.tokenizer = tokenizer
        self.history_window = history_window
        self.history_tokens = history_tokens
        self.list_candidates = list_candidates
        self.system_prompt = system_prompt.strip()
        self._encode = lru_cache(maxsize=8192)(self._encode_uncached)
        self._derive_glue()

    # -- the chat template, asked once -------------------------------------------------------

    def _render(self, conversation: list[Message], generation_prompt: bool) -> str:
        try:
            text = self.tokenizer.apply_chat_template(
                conversation, tokenize=False, add_generation_prompt=generation_prompt
            )
        except Exception as exc:  # jinja errors, or no template at all
            raise PolicyError(
                f"the tokenizer's chat template cannot render a system/user/assistant "
                f"conversation ({exc}); use an instruct model with a chat template"
            ) from exc
        if not isinstance(text, str):
            raise PolicyError("apply_chat_template(tokenize=False) did not return text")
        return text

    def _derive_glue(self) -> None:
        u1, a1, u2, a2, u3 = _SENTINELS
        convo = [
            {"role": "system", "content": self.system_prompt},
            {"role": "user", "content": u1},
            {"role": "assistant", "content": a1},
            {"role": "user", "content": u2},
            {"role": "assistant", "content": a2},
            {"role": "user", "content": u3},
        ]
        full = self._render(convo, generation_prompt=True)
        ended = self._render(convo[:3], generation_prompt=False)
        if any(s not in full for s in _SENTINELS) or a1 not in ended:
            raise PolicyError(
                "the tokenizer's chat template drops or rewrites message contents; mctsep needs "
                "a template that prints each message's content verbatim"
            )
        head = _between(full, None, u1)  # system turn + user header (+ BOS text, if any)
        user_to_assistant = _between(full, u1, a1)
        assistant_to_user = _between(full, a1, u2)  # glue before a user turn that is not last
        tail = _between(full, u3, None)  # end of the last user turn + generation prompt
        assistant_end = _between(ended, a1, None)
        # A template that marks the start of the final user turn cannot be prefix-stable (the
        # mark moves every step). The renderer keeps the stable glue, so its ids then differ
        # from the template's own rendering of messages() in that one place.
        self.template_marks_last_turn = (
            _between(full, a2, u3) != assistant_to_user
            or _between(full, u2, a2) != user_to_assistant
        )
        if not assistant_end.strip():
            raise PolicyError("the chat template does not close an assistant turn")
        self.glue = Glue(self._encode(head), self._encode(user_to_assistant),
                         self._encode(assistant_to_user), self._encode(tail))
        # The scored continuation ends with the end-of-turn token: everything the template
        # writes after an assistant message up to and including its first special token
        # ("<|im_end|>" for ChatML, "<|eot_id|>" for Llama 3).
        end_ids = self._encode(assistant_end)
        special = set(self.tokenizer.all_special_ids)
        cut = next((i + 1 for i, t in enumerate(end_ids) if t in special), len(end_ids))
        self.end_of_turn_ids: tuple[int, ...] = tuple(end_ids[:cut])
        self.stop_ids: tuple[int, ...] = tuple(t for t in self.end_of_turn_ids if t in special)

    def _encode_uncached(self, text: str) -> tuple[int, ...]:
        return tuple(self.tokenizer.encode(text, add_special_tokens=False))

    def encode(self, text: str) -> tuple[int, ...]:
        """``text``'s ids as one segment (no special tokens added), remembered."""
        return self._encode(text)

    # -- public ------------------------------------------------------------------------------

    def messages(
        self,
        state: State,
        candidates: Sequence[str] | None = None,
        question: str | None = None,
    ) -> list[Message]:
        """Messages exactly as :meth:`prompt_ids` tokenises them."""
        listed = candidates if self.list_candidates else None
        return messages(
            state,
            listed,
            question=question,
            system_prompt=self.system_prompt,
            history=self.history(state),
        )

    def history(self, state: State) -> tuple[tuple[str, str], ...]:
        """The (action, observation) pairs the prompt shows: the window's, then the most recent
        ones whose prefix (:meth:`prefix_ids`) fits in ``history_tokens``."""
        pairs = windowed_history(state, self.history_window)
        if self.history_tokens is None:
            return pairs
        used = len(self.glue.head) + len(self._encode(first_user_turn(state)))
        glue = len(self.glue.user_to_assistant) + len(self.glue.assistant_to_user)
        kept = 0
        for action, observation in reversed(pairs):
            cost = glue + len(self._encode(action.strip())) + len(self._encode(observation.strip()))
            if used + cost > self.history_tokens:
                break
            used += cost
            kept += 1
        return pairs[len(pairs) - kept :]

    def prefix_ids(self, state: State) -> list[int]:
        """Ids up to the end of the last observation's content: shared by all of its children."""
        ids = [*self.glue.head, *self._encode(first_user_turn(state))]
        for action, observation in self.history(state):
            ids += self.glue.user_to_assistant
            ids += self._encode(action.strip())
            ids += self.glue.assistant_to_user
            ids += self._encode(observation.strip())
        return ids

    def suffix_ids(
        self, candidates: Sequence[str] | None = None, question: str | None = None
    ) -> list[int]:
        """Ids after the prefix: candidate list / question, end of turn, generation prompt."""
        listed = candidates if self.list_candidates else None
        extra = last_turn_suffix(listed, question)
        return [*(self._encode(extra) if extra else ()), *self.glue.tail]

    def prompt_ids(
        self,
        state: State,
        candidates: Sequence[str] | None = None,
        question: str | None = None,
    ) -> list[int]:
        """The whole prompt; the model's reply starts right after it."""
        return self.prefix_ids(state) + self.suffix_ids(candidates, question)

    def continuation_ids(self, action: str) -> list[int]:
        """What prior() scores for ``action``: its tokens followed by the end-of-turn token(s),
        so that "go to desk 1" is not credited with the probability mass of "go to desk 10"."""
        return [*self._encode(action.strip()), *self.end_of_turn_ids]
