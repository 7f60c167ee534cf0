from __future__ import annotations

import pytest

from mctsep.core.state import State
from mctsep.policy.base import PolicyError
from mctsep.policy.prompts import (
    CANDIDATES_HEADER,
    CRITIC_QUESTION,
    SYSTEM_PROMPT,
    PromptRenderer,
    messages,
)
from tests.policy.helpers import CANDIDATES, FIRST_OBSERVATION, GOAL, states


def template_ids(tokenizer, conversation) -> list[int]:
    text = tokenizer.apply_chat_template(conversation, tokenize=False, add_generation_prompt=True)
    return tokenizer.encode(text, add_special_tokens=False)


def test_system_prompt_is_the_papers_text_only_prompt():
    assert SYSTEM_PROMPT.startswith(
        "You are an AI robot agent in an interactive environment. Your goal is to accomplish "
        "the given task through a series of actions. Follow these guidelines:\n- Carefully"
    )
    assert SYSTEM_PROMPT.count("\n- ") == 5
    assert SYSTEM_PROMPT.endswith(
        "- Your response must be exactly one action name chosen strictly from provided "
        "candidate actions"
    )


def test_messages_alternate_and_list_candidates_in_last_user_turn_only():
    state = states()[3]
    turns = messages(state, CANDIDATES)
    assert [t["role"] for t in turns] == ["system", "user"] + ["assistant", "user"] * 3
    assert turns[1]["content"] == FIRST_OBSERVATION
    assert [t["content"] for t in turns[2::2]] == list(state.actions)
    listed = [t for t in turns if CANDIDATES_HEADER in t["content"]]
    assert listed == [turns[-1]]
    assert turns[-1]["content"].endswith("\n".join(CANDIDATES))
    assert CANDIDATES_HEADER not in messages(state, None)[-1]["content"]


def test_goal_is_added_only_when_the_observation_lacks_it():
    assert messages(State(GOAL, FIRST_OBSERVATION))[1]["content"] == FIRST_OBSERVATION
    bare = messages(State("buy a red mug", "You are on the search page."))[1]["content"]
    assert bare == "You are on the search page.\n\nYour task is to: buy a red mug"


def test_history_window_keeps_first_observation_and_last_pairs():
    state = states()[5]
    turns = messages(state, history_window=2)
    assert turns[1]["content"] == FIRST_OBSERVATION
    assert [t["content"] for t in turns[2::2]] == list(state.actions[-2:])


@pytest.fixture(params=["tiny", "smollm2"])
def tokenizer(request, tiny_tokenizer):
    return tiny_tokenizer if request.param == "tiny" else request.getfixturevalue("smol_tokenizer")


def test_child_prefix_extends_parent_token_for_token(tokenizer):
    renderer = PromptRenderer(tokenizer)
    chain = states()
    for parent, child in zip(chain, chain[1:], strict=False):
        parent_ids = renderer.prefix_ids(parent)
        assert renderer.prefix_ids(child)[: len(parent_ids)] == parent_ids
        assert renderer.prompt_ids(child, CANDIDATES)[: len(parent_ids)] == parent_ids
        assert len(renderer.prefix_ids(child)) > len(parent_ids)


def test_without_candidate_list_whole_prompt_of_parent_prefixes_child(tokenizer):
    renderer = PromptRenderer(tokenizer, list_candidates=False)
    chain = states()
    for parent, child in zip(chain, chain[1:], strict=False):
        prompt = renderer.prompt_ids(parent, CANDIDATES)
        assert renderer.prompt_ids(child, CANDIDATES)[: len(prompt)] == prompt


def test_token_ids_equal_the_chat_template_rendering_of_messages(tokenizer):
    renderer = PromptRenderer(tokenizer)
    for state in states():
        for candidates, question in ((CANDIDATES, None), (None, None), (None, CRITIC_QUESTION)):
            ids = renderer.prompt_ids(state, candidates, question=question)
            assert ids == template_ids(tokenizer, renderer.messages(state, candidates, question))


def test_history_tokens_keeps_the_most_recent_pairs_that_fit(tokenizer):
    full = PromptRenderer(tokenizer)
    state = states()[-1]
    whole = len(full.prefix_ids(state))
    head = len(full.prefix_ids(State(state.goal, state.observation)))
    budget = (head + whole) // 2
    renderer = PromptRenderer(tokenizer, history_tokens=budget)
    kept = renderer.history(state)
    assert 0 < len(kept) < len(state.history) and kept == state.history[-len(kept):]
    assert len(renderer.prefix_ids(state)) <= budget  # the budget holds ...
    one_more = PromptRenderer(tokenizer, history_window=len(kept) + 1)
    assert len(one_more.prefix_ids(state)) > budget  # ... and is used: one more pair would not
    # messages and ids agree under the budget too (training rows render messages)
    ids = renderer.prompt_ids(state, CANDIDATES)
    assert ids == template_ids(tokenizer, renderer.messages(state, CANDIDATES))
    turns = renderer.messages(state, CANDIDATES)
    assert turns[1]["content"] == FIRST_OBSERVATION  # the goal stays
    assert PromptRenderer(tokenizer, history_tokens=1).history(state) == ()


def test_continuation_ends_with_the_end_of_turn_token(tokenizer):
    renderer = PromptRenderer(tokenizer)
    im_end = tokenizer.convert_tokens_to_ids("<|im_end|>")
    assert renderer.end_of_turn_ids == (im_end,)
    ids = renderer.continuation_ids("go to desk 1")
    assert ids[-1] == im_end
    assert ids[:-1] == tokenizer.encode("go to desk 1", add_special_tokens=False)
    # The child's prefix holds exactly these tokens for its action (what prior() scored).
    prefix = renderer.prefix_ids(states()[1])
    assert any(prefix[i : i + len(ids)] == ids for i in range(len(prefix)))


def test_history_window_edge_keeps_only_the_head_in_common(tiny_tokenizer):
    renderer = PromptRenderer(tiny_tokenizer, history_window=2)
    chain = states()
    head = len(renderer.prefix_ids(chain[0]))
    # Inside the window the prefix still extends.
    assert renderer.prefix_ids(chain[2])[: len(renderer.prefix_ids(chain[1]))] == (
        renderer.prefix_ids(chain[1])
    )
    # Past it the oldest kept pair changes: only system prompt + first observation are shared.
    parent, child = renderer.prefix_ids(chain[3]), renderer.prefix_ids(chain[4])
    common = next(i for i, (a, b) in enumerate(zip(parent, child, strict=False)) if a != b)
    assert head <= common < len(parent)


def test_template_with_a_date_and_a_special_final_turn(tiny_tokenizer):
    """A Llama-3-like template: the system turn carries today's date and the last user turn
    is marked. The segment renderer stays prefix-stable and flags the mark."""
    import copy

    tok = copy.deepcopy(tiny_tokenizer)
    tok.chat_template = (
        "{{ '<|im_start|>system\\nToday: ' + strftime_now('%d %b %Y') + '\\n' }}"
        "{{ messages[0]['content'] + '<|im_end|>\\n' }}"
        "{% for message in messages[1:] %}{{ '<|im_start|>' + message['role'] + '\\n' }}"
        "{% if loop.last and message['role'] == 'user' %}{{ '[latest] ' }}{% endif %}"
        "{{ message['content'] + '<|im_end|>\\n' }}{% endfor %}"
        "{% if add_generation_prompt %}{{ '<|im_start|>assistant\\n' }}{% endif %}"
    )
    renderer = PromptRenderer(tok)
    chain = states()
    for parent, child in zip(chain, chain[1:], strict=False):
        parent_ids = renderer.prefix_ids(parent)
        assert renderer.prefix_ids(child)[: len(parent_ids)] == parent_ids
    assert renderer.template_marks_last_turn
    text = tok.decode(renderer.prompt_ids(chain[2], CANDIDATES))
    assert "[latest]" not in text  # the stable glue is used for every user turn
    assert text.startswith("<|im_start|>system\nToday: ")
    assert not PromptRenderer(tiny_tokenizer).template_marks_last_turn


def test_template_that_rewrites_content_is_refused(tiny_tokenizer):
    import copy

    tok = copy.deepcopy(tiny_tokenizer)
    tok.chat_template = "{% for m in messages %}{{ m['content'] | upper }}{% endfor %}"
    with pytest.raises(PolicyError, match="content"):
        PromptRenderer(tok)
