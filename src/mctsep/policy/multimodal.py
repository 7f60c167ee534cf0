"""Prompts for a vision-language policy: the paper's selective state representation (section 3.3).

Layout (paper, appendix "Multi-Modal Prompt")::

    system     MULTIMODAL_SYSTEM_PROMPT
    user       o_0's text [+ o_0's frame]
    assistant  {"what_you_see": tau_1, "action": a_1}
    user       o_1's text [+ o_1's frame]
    ...
    user       o_t's text + o_t's frame + "\\n\\nCandidate actions:\\n<one per line>"
    assistant  {"what_you_see": "   <- describe() writes tau_{t+1}, prior() scores the rest

``representation="selective"`` (the paper's): only the current frame o_t is an image; an earlier
observation keeps its text, and what the agent saw there is the note tau_i it wrote with the
action it took (``State.notes``), in that action's assistant turn. The prompt then grows by text,
not by images. ``"full"`` keeps every frame, for comparison.

Token ids come from segments as in ``policy.prompts.PromptRenderer`` (whose glue between turns
this renderer reuses): each text content, each image's tokens as the processor expands them
(Qwen2-VL: <|vision_start|>, one <|image_pad|> per merged patch, <|vision_end|>), and each reply
as its JSON pieces ``{"what_you_see": "`` + note + ``", "action": "`` + action + ``"}``, so that
the reply a past turn shows is token for token what was written and scored in it. The ids equal
the processor's own tokenisation of :meth:`MultimodalRenderer.messages` wherever every segment
border is a pre-token border (a note that starts and ends with a letter or digit); elsewhere the
segments are the canonical ids (the policy's own, which training rows must share).

Under ``selective``, a child's prompt shares its parent's up to the parent's last observation
text (its frame is gone); under ``full`` it extends the parent's prefix, as text prompts do.
The frame goes after the observation's text in a user turn, so the text stays in the shared part.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from mctsep.config import PolicyConfig
from mctsep.core.frames import frame_sha
from mctsep.core.state import State
from mctsep.policy.base import PolicyError
from mctsep.policy.prompts import (
    PromptRenderer,
    first_user_turn,
    last_turn_suffix,
    windowed_history,
)

# Verbatim from the paper's appendix (Multi-Modal Prompt); the LaTeX itemize became "- " lines,
# the nested one indented, \textbf{"what\_you\_see"} plain "what_you_see".
MULTIMODAL_SYSTEM_PROMPT = (
    "You are an AI robot agent in an interactive environment. Your goal is to accomplish the "
    "given task through a series of actions. Follow these guidelines:\n"
    "- Carefully analyze the task requirements. When searching for objects, use common sense to "
    "predict likely locations\n"
    "- For tasks involving multiple objects, keep a mental count of collected or placed items\n"
    "- Respond only with a JSON object containing:\n"
    '  - "what_you_see": your detailed observation\n'
    '  - "action": one action name'
)

REPRESENTATIONS = ("selective", "full")
NOTE_KEY = "what_you_see"
ACTION_KEY = "action"
# The reply in pieces: json.dumps({NOTE_KEY: note, ACTION_KEY: action}) is
# REPLY_OPEN + escape(note) + REPLY_MID + escape(action) + REPLY_CLOSE.
REPLY_OPEN = '{"' + NOTE_KEY + '": "'
REPLY_MID = '", "' + ACTION_KEY + '": "'
REPLY_CLOSE = '"}'

Part = dict[str, Any]
Message = dict[str, Any]  # {"role": ..., "content": [Part, ...]}

_SENTINELS = ("\x01mctsep-before-image\x01", "\x01mctsep-after-image\x01")


def escape(text: str) -> str:
    """``text`` as it stands inside a JSON string (quotes, backslashes, newlines escaped)."""
    return json.dumps(text, ensure_ascii=False)[1:-1]


def reply_text(note: str | None, action: str) -> str:
    """The assistant's reply for (note, action): the paper's JSON object."""
    return REPLY_OPEN + escape((note or "").strip()) + REPLY_MID + escape(action.strip()) + \
        REPLY_CLOSE


def text_part(text: str) -> Part:
    return {"type": "text", "text": text}


def image_part(frame: Any) -> Part:
    return {"type": "image", "image": frame}


@dataclass(frozen=True, slots=True)
class Shown:
    """One step of the history as the prompt shows it: the reply (note, action) and the next
    user turn (observation text, and its frame where the representation keeps it)."""

    action: str
    note: str | None
    observation: str
    frame: Any = None


def shown_steps(
    state: State, representation: str, history_window: int | None = None
) -> tuple[Any, list[Shown]]:
    """The first observation's frame as shown (None: not shown) and the shown steps.

    ``selective`` shows the current frame only, ``full`` every frame; ``history_window`` keeps
    the first observation and the last N steps, as for text prompts."""
    if representation not in REPRESENTATIONS:
        raise ValueError(f"representation must be one of {REPRESENTATIONS}, got "
                         f"{representation!r}")
    pairs = windowed_history(state, history_window)
    skipped = state.depth - len(pairs)

    def frame(index: int) -> Any:
        if representation == "full" or index == state.depth:
            return state.frame_at(index)
        return None

    steps = [Shown(action, state.note_at(skipped + j), observation, frame(skipped + j + 1))
             for j, (action, observation) in enumerate(pairs)]
    return frame(0), steps


def messages(
    state: State,
    candidates: Sequence[str] | None = None,
    *,
    representation: str = "selective",
    history_window: int | None = None,
    question: str | None = None,
    system_prompt: str = MULTIMODAL_SYSTEM_PROMPT,
) -> list[Message]:
    """The conversation for ``state`` as chat messages with content parts (a frame as an image
    part holding the frame itself); ``candidates`` / ``question`` as in ``prompts.messages``."""
    first, steps = shown_steps(state, representation, history_window)

    def user(text: str, frame: Any) -> Message:
        parts = [text_part(text)] + ([image_part(frame)] if frame is not None else [])
        return {"role": "user", "content": parts}

    turns: list[Message] = [
        {"role": "system", "content": [text_part(system_prompt.strip())]},
        user(first_user_turn(state), first),
    ]
    for step in steps:
        turns.append({"role": "assistant",
                      "content": [text_part(reply_text(step.note, step.action))]})
        turns.append(user(step.observation.strip(), step.frame))
    suffix = last_turn_suffix(candidates, question)
    if suffix:
        turns[-1]["content"].append(text_part(suffix))
    return turns


def renderer_options(config: PolicyConfig) -> dict[str, Any]:
    """The prompt settings of ``config`` (``MultimodalRenderer``'s keywords): the policy and the
    training rows read them here, so a row's prompt is one the policy sees. ``system_prompt``
    None is the paper's Multi-Modal Prompt."""
    if config.history_tokens is not None:
        raise PolicyError("policy.history_tokens is not supported by the vlm backend: use "
                          "policy.history_window")
    return {"representation": config.state_representation,
            "history_window": config.history_window,
            "list_candidates": config.list_candidates,
            "system_prompt": config.system_prompt or MULTIMODAL_SYSTEM_PROMPT}


def config_messages(
    config: PolicyConfig, state: State, candidates: Sequence[str] | None = None
) -> list[Message]:
    """The conversation ``config``'s policy is shown in ``state`` (with ``candidates``), as
    :meth:`MultimodalRenderer.messages` gives it, without a processor (training rows)."""
    options = renderer_options(config)
    listed = candidates if options.pop("list_candidates") else None
    return messages(state, listed, **options)


def frame_digest(frame: Any) -> str:
    """A digest of a frame's pixels (``core.frames.frame_sha``, the name its PNG file has): the
    cache keys of two prompts that show different frames differ where the frames are."""
    return frame_sha(frame)


@dataclass(frozen=True, slots=True)
class EncodedImage:
    """One frame as the processor gives it to the model: its tokens (placeholders expanded),
    their modality types (1 at image tokens) and its tensors (``pixel_values``, Qwen2-VL's
    ``image_grid_thw``, ...), each with the image along dimension 0."""

    digest: str
    ids: tuple[int, ...]
    types: tuple[int, ...]
    inputs: dict[str, Any]


@dataclass(frozen=True, slots=True)
class ImageSpan:
    start: int  # index of the image's first token in the prompt
    image: EncodedImage

    @property
    def end(self) -> int:
        return self.start + len(self.image.ids)


@dataclass(frozen=True, slots=True)
class MultimodalPrompt:
    """Token ids with the images they hold; ``prefix`` is the state's prefix length (through
    its last observation, frame included), which all of the state's questions share."""

    ids: tuple[int, ...]
    images: tuple[ImageSpan, ...] = ()
    prefix: int = 0

    def __len__(self) -> int:
        return len(self.ids)

    def extend(self, more: Sequence[int]) -> MultimodalPrompt:
        return replace(self, ids=(*self.ids, *more))

    def key(self) -> list[int]:
        """The ids as the prefix cache knows them: each image's first token replaced by a
        (negative) number from its digest, since the same placeholders stand for any frame."""
        key = list(self.ids)
        for span in self.images:
            key[span.start] = -1 - int(span.image.digest[:15], 16)
        return key

    def token_types(self) -> list[int]:
        """0 for text tokens, the processor's type (1: image) for each image's tokens."""
        types = [0] * len(self.ids)
        for span in self.images:
            types[span.start : span.end] = span.image.types
        return types

    def snap(self, start: int) -> int:
        """``start`` moved back to the start of the image it falls inside, if any: an image's
        tokens are computed from its whole frame, so a prefill never begins inside one."""
        for span in self.images:
            if span.start < start < span.end:
                return span.start
        return start

    def images_from(self, start: int) -> list[EncodedImage]:
        """The images whose tokens all lie at or after ``start`` (those a prefill from there
        feeds)."""
        return [span.image for span in self.images if span.start >= start]


class _Builder:
    def __init__(self) -> None:
        self.ids: list[int] = []
        self.images: list[ImageSpan] = []

    def add(self, ids: Sequence[int]) -> None:
        self.ids += ids

    def add_image(self, image: EncodedImage) -> None:
        self.images.append(ImageSpan(len(self.ids), image))
        self.ids += image.ids

    def build(self, prefix: int | None = None) -> MultimodalPrompt:
        return MultimodalPrompt(tuple(self.ids), tuple(self.images),
                                len(self.ids) if prefix is None else prefix)


class _PartsTemplate:
    """A processor's chat template in a text tokenizer's clothes, for ``PromptRenderer``'s glue:
    string contents become one text part (vision templates expect lists of parts)."""

    def __init__(self, processor: Any) -> None:
        self.processor = processor
        self.tokenizer = processor.tokenizer
        self.all_special_ids: list[int] = list(self.tokenizer.all_special_ids)

    def apply_chat_template(self, conversation: Any, **kwargs: Any) -> Any:
        parts = [{"role": m["role"], "content": [text_part(m["content"])]} for m in conversation]
        return self.processor.apply_chat_template(parts, **kwargs)

    def encode(self, text: str, **kwargs: Any) -> list[int]:
        return self.tokenizer.encode(text, **kwargs)


class MultimodalRenderer:
    """Token ids (with images) for states, built from segments; see the module docstring.

    ``processor`` is a transformers processor (its tokenizer, image processor and chat
    template); ``image_cache`` frames keep their encoding (a state's frame is asked about by its
    describe, prior and critic prompts, and by its children's under ``full``).
    """

    def __init__(
        self,
        processor: Any,
        *,
        representation: str = "selective",
        history_window: int | None = None,
        list_candidates: bool = True,
        system_prompt: str = MULTIMODAL_SYSTEM_PROMPT,
        image_cache: int = 256,
    ) -> None:
        if representation not in REPRESENTATIONS:
            raise ValueError(f"representation must be one of {REPRESENTATIONS}, got "
                             f"{representation!r}")
        self.processor = processor
        self.representation = representation
        self.history_window = history_window
        self.list_candidates = list_candidates
        self.text = PromptRenderer(_PartsTemplate(processor), history_window=history_window,
                                   list_candidates=list_candidates, system_prompt=system_prompt)
        self.system_prompt = self.text.system_prompt
        self.end_of_turn_ids = self.text.end_of_turn_ids
        self.stop_ids = self.text.stop_ids
        self.image_text = self._image_text()
        self.image_token_id = getattr(processor, "image_token_id", None)
        self._image_cache = image_cache
        self._images: OrderedDict[str, EncodedImage] = OrderedDict()

    def _image_text(self) -> str:
        """What the chat template writes for an image part (Qwen2-VL:
        ``<|vision_start|><|image_pad|><|vision_end|>``), before the processor expands it."""
        before, after = _SENTINELS
        convo = [{"role": "user",
                  "content": [text_part(before), {"type": "image"}, text_part(after)]}]
        try:
            rendered = self.processor.apply_chat_template(convo, tokenize=False)
        except Exception as exc:  # jinja errors, or no template at all
            raise PolicyError(f"the processor's chat template cannot render an image part "
                              f"({exc}); use a vision-language model's processor") from exc
        if before not in rendered or after not in rendered:
            raise PolicyError("the processor's chat template drops text parts next to an image")
        between = rendered[rendered.index(before) + len(before) : rendered.index(after)]
        if not between:
            raise PolicyError("the processor's chat template writes nothing for an image part: "
                              "use a vision-language model's processor")
        return between

    # -- images --------------------------------------------------------------------------------

    def encode_image(self, frame: Any) -> EncodedImage:
        """``frame``'s tokens and tensors, remembered by its digest."""
        digest = frame_digest(frame)
        found = self._images.get(digest)
        if found is not None:
            self._images.move_to_end(digest)
            return found
        out = self.processor(text=[self.image_text], images=[frame], return_tensors="pt",
                             add_special_tokens=False)
        ids = tuple(int(t) for t in out["input_ids"][0].tolist())
        if "mm_token_type_ids" in out:
            types = tuple(int(t) for t in out["mm_token_type_ids"][0].tolist())
        else:
            types = tuple(int(t == self.image_token_id) for t in ids)
        text_keys = ("input_ids", "attention_mask", "mm_token_type_ids", "token_type_ids")
        inputs = {k: v for k, v in out.items() if k not in text_keys}
        found = EncodedImage(digest, ids, types, inputs)
        self._images[digest] = found
        while len(self._images) > self._image_cache:
            self._images.popitem(last=False)
        return found

    # -- prompts -------------------------------------------------------------------------------

    def messages(
        self, state: State, candidates: Sequence[str] | None = None, question: str | None = None
    ) -> list[Message]:
        """Messages exactly as :meth:`prompt` builds its ids (see the module docstring)."""
        return messages(state, candidates if self.list_candidates else None,
                        representation=self.representation, history_window=self.history_window,
                        question=question, system_prompt=self.system_prompt)

    def _user(self, out: _Builder, text: str, frame: Any) -> None:
        out.add(self.text.encode(text))
        if frame is not None:
            out.add_image(self.encode_image(frame))

    def reply_ids(self, note: str | None, action: str | None = None) -> list[int]:
        """A reply's ids up to and including the note (``action`` None: the note is still
        open, as describe() and prior() continue it), else the whole reply."""
        encode = self.text.encode
        ids = [*encode(REPLY_OPEN)]
        if note:
            ids += encode(escape(note.strip()))
        if action is not None:
            ids += self._action_ids(action)
        return ids

    def prefix(self, state: State) -> MultimodalPrompt:
        """Up to the end of the last observation's content, its frame included."""
        glue = self.text.glue
        first, steps = shown_steps(state, self.representation, self.history_window)
        out = _Builder()
        out.add(glue.head)
        self._user(out, first_user_turn(state), first)
        for step in steps:
            out.add(glue.user_to_assistant)
            out.add(self.reply_ids(step.note, step.action))
            out.add(glue.assistant_to_user)
            self._user(out, step.observation.strip(), step.frame)
        return out.build()

    def prompt(
        self,
        state: State,
        candidates: Sequence[str] | None = None,
        question: str | None = None,
        *,
        reply: bool = False,
        note: str | None = None,
    ) -> MultimodalPrompt:
        """The prompt for ``state``; with ``reply`` the assistant's reply is opened
        (``{"what_you_see": "``) and ``note`` written into it."""
        listed = candidates if self.list_candidates else None
        prompt = self.prefix(state).extend(self.text.suffix_ids(listed, question))
        return prompt.extend(self.reply_ids(note)) if reply else prompt

    def continuation_ids(self, action: str) -> list[int]:
        """What prior() scores for ``action`` after the note: ``", "action": "<a>"}`` and
        the end-of-turn token(s)."""
        return [*self._action_ids(action), *self.end_of_turn_ids]

    def _action_ids(self, action: str) -> list[int]:
        encode = self.text.encode
        return [*encode(REPLY_MID), *encode(escape(action.strip())), *encode(REPLY_CLOSE)]
