"""policy.multimodal: the paper's selective representation (only the current frame is an image,
earlier steps keep text and notes) and the full one, as messages and as token ids that equal the
processor's own tokenisation of those messages; on the tiny Qwen2-VL's processor."""

from __future__ import annotations

import json

import pytest

from mctsep.core.state import State
from mctsep.policy.backends.vlm.loading import load_processor
from mctsep.policy.multimodal import (
    MULTIMODAL_SYSTEM_PROMPT,
    MultimodalRenderer,
    messages,
    reply_text,
)
from tests.tiny_vlm import frames

FIRST = "Your task is to: go to the red ball\n\nThe image is your view"
VIEW = "The image is your view"
STEPS = [("turn left", "a grey wall ahead"), ("go forward", "a red ball two steps ahead")]
CANDIDATES = ["turn left", "turn right", "go forward"]


def visual_states(count: int = 3, seed: int = 0) -> list[State]:
    """s_0 .. s_2 with a frame each and a note with each action."""
    shown = frames(count, seed)
    out = [State("go to the red ball", FIRST, frames=(shown[0],))]
    for i, (action, note) in enumerate(STEPS[: count - 1]):
        out.append(out[-1].child(action, VIEW, shown[i + 1], note))
    return out


@pytest.fixture(scope="module")
def processor(tiny_vlm):
    return load_processor(tiny_vlm)


def _images(convo) -> list:
    return [p["image"] for m in convo for p in m["content"] if p["type"] == "image"]


def test_the_system_turn_is_the_papers_multimodal_prompt() -> None:
    assert MULTIMODAL_SYSTEM_PROMPT.startswith(
        "You are an AI robot agent in an interactive environment. Your goal is to accomplish the "
        "given task through a series of actions. Follow these guidelines:\n")
    assert '- Respond only with a JSON object containing:\n  - "what_you_see": your detailed ' \
           'observation\n  - "action": one action name' in MULTIMODAL_SYSTEM_PROMPT
    convo = messages(visual_states()[0])
    assert convo[0] == {"role": "system",
                        "content": [{"type": "text", "text": MULTIMODAL_SYSTEM_PROMPT}]}


def test_selective_keeps_only_the_current_frame_and_full_keeps_all() -> None:
    state = visual_states()[-1]
    selective = messages(state, CANDIDATES)
    assert len(_images(selective)) == 1
    assert _images(selective)[0] is state.frame
    assert [p["type"] for p in selective[-1]["content"]] == ["text", "image", "text"]
    assert all(p["type"] == "text" for m in selective[:-1] for p in m["content"])
    full = messages(state, CANDIDATES, representation="full")
    assert [id(f) for f in _images(full)] == [id(f) for f in state.frames]
    users = [m for m in full if m["role"] == "user"]
    assert all(sum(p["type"] == "image" for p in m["content"]) == 1 for m in users)
    assert selective[-1]["content"][-1]["text"].startswith("\n\nCandidate actions:\nturn left\n")
    with pytest.raises(ValueError, match="representation"):
        messages(state, representation="some")


def test_notes_are_in_the_assistant_turns_as_the_papers_json() -> None:
    state = visual_states()[-1]
    replies = [m["content"][0]["text"] for m in messages(state) if m["role"] == "assistant"]
    assert [json.loads(r) for r in replies] == [
        {"what_you_see": note, "action": action} for action, note in STEPS]
    assert replies[0] == json.dumps({"what_you_see": "a grey wall ahead", "action": "turn left"})
    assert reply_text(None, "go forward") == '{"what_you_see": "", "action": "go forward"}'


def test_a_text_state_renders_without_images() -> None:
    state = State("go to the red ball", FIRST).child("turn left", "You see a wall")
    convo = messages(state, CANDIDATES, representation="full")
    assert not _images(convo)
    assert json.loads(convo[2]["content"][0]["text"]) == {"what_you_see": "",
                                                          "action": "turn left"}


@pytest.mark.parametrize("representation", ["selective", "full"])
def test_ids_equal_the_processors_tokenisation_of_the_messages(processor, representation):
    renderer = MultimodalRenderer(processor, representation=representation)
    for state in visual_states():
        for candidates, question in ((CANDIDATES, None), (None, "Is it done?"), (None, None)):
            prompt = renderer.prompt(state, candidates, question)
            convo = renderer.messages(state, candidates, question)
            text = processor.apply_chat_template(convo, tokenize=False, add_generation_prompt=True)
            images = _images(convo)
            expected = processor(text=[text], images=images or None, return_tensors="pt")
            assert list(prompt.ids) == expected["input_ids"][0].tolist()
            assert len(prompt.images) == len(images)
            assert prompt.token_types() == expected["mm_token_type_ids"][0].tolist()


def test_children_share_the_parents_prompt_up_to_its_dropped_frame(processor) -> None:
    chain = visual_states()
    selective = MultimodalRenderer(processor)
    full = MultimodalRenderer(processor, representation="full")
    for parent, child in zip(chain, chain[1:], strict=False):
        kept = full.prefix(parent).ids
        assert full.prefix(child).ids[: len(kept)] == kept  # full: the prefix only grows
        before_frame = selective.prefix(parent).images[-1].start
        shared = selective.prefix(parent).ids[:before_frame]
        assert selective.prefix(child).ids[:before_frame] == shared
        assert len(selective.prefix(child).images) == 1


def test_cache_keys_tell_frames_apart_and_prefixes_end_at_the_last_observation(processor):
    renderer = MultimodalRenderer(processor)
    one, other = visual_states(seed=1)[-1], visual_states(seed=2)[-1]
    assert one == other  # same text: states compare equal without their frames
    assert renderer.prompt(one).ids == renderer.prompt(other).ids
    key, other_key = renderer.prompt(one).key(), renderer.prompt(other).key()
    first_image = renderer.prompt(one).images[0].start
    assert key[:first_image] == other_key[:first_image] and key != other_key
    assert renderer.prompt(one).key() == key
    prompt = renderer.prompt(one, CANDIDATES, reply=True, note="a red ball")
    assert prompt.prefix == renderer.prefix(one).images[-1].end == len(renderer.prefix(one))
    span = prompt.images[0]
    assert prompt.snap(span.start + 3) == span.start and prompt.snap(span.end) == span.end
    reply = renderer.text.encode('{"what_you_see": "') + renderer.text.encode("a red ball")
    assert prompt.ids[-len(reply):] == reply
