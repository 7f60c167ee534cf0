"""VLMPolicy on the tiny random Qwen2-VL: the prior against one uncached full forward per
candidate (the model positions those itself), the image prefilled once per state, notes
remembered, free replies read and counted, and the factory's view of the backend."""

from __future__ import annotations

import math

import pytest
import torch

from mctsep.core.state import State
from mctsep.policy.backends.vlm.inputs import image_inputs, next_position
from mctsep.policy.base import Describer, GenerativePolicy, Policy, PolicyError
from mctsep.policy.factory import policy_identity, prompt_renderer
from mctsep.policy.memo import DescribingMemoPolicy, MemoPolicy, memoised
from mctsep.policy.multimodal import MultimodalRenderer
from tests.policy.backends.vlm.conftest import vlm_config
from tests.policy.test_multimodal import CANDIDATES, FIRST, visual_states
from tests.tiny_vlm import frames

ACTIONS = [*CANDIDATES, "pick up", "toggle"]


def naive_scores(policy, state, candidates) -> list[float]:
    """One full forward per candidate over prompt + note + continuation: no cache, no
    positions passed (Qwen2-VL computes its multimodal positions from the whole sequence)."""
    prompt = policy.renderer.prompt(state, candidates, reply=True, note=policy.describe(state))
    inputs = image_inputs([span.image for span in prompt.images], policy.device)
    out = []
    for candidate in candidates:
        cont = policy.renderer.continuation_ids(candidate)
        ids = torch.tensor([[*prompt.ids, *cont]])
        types = torch.tensor([prompt.token_types() + [0] * len(cont)])
        with torch.no_grad():
            logits = policy.model(input_ids=ids, mm_token_type_ids=types, use_cache=False,
                                  **inputs).logits[0].float()
        logp = logits.log_softmax(-1)
        total = sum(float(logp[len(prompt) - 1 + j, t]) for j, t in enumerate(cont))
        out.append(total if policy.action_score == "sum" else total / len(cont))
    return out


def softmax(xs: list[float]) -> list[float]:
    top = max(xs)
    ws = [math.exp(x - top) for x in xs]
    return [w / sum(ws) for w in ws]


@pytest.mark.parametrize(("representation", "action_score"),
                         [("selective", "sum"), ("full", "sum"), ("selective", "mean")])
def test_prior_equals_one_uncached_forward_per_candidate(make_vlm, representation, action_score):
    policy = make_vlm(state_representation=representation, action_score=action_score)
    text_state = State("go to the red ball", FIRST).child("turn left", "a wall ahead")
    for state in [*visual_states(), text_state]:
        expected = naive_scores(policy, state, ACTIONS)
        assert policy.scores(state, ACTIONS) == pytest.approx(expected, abs=1e-4)
        probs = policy.prior(state, ACTIONS)
        assert probs == pytest.approx(softmax(expected), abs=1e-4)
        assert sum(probs) == pytest.approx(1.0, abs=1e-9)
    assert max(probs) - min(probs) > 0.01  # peaked random weights tell candidates apart
    # the check exercises multimodal positions: text after an image sits before its index
    prompt = policy.renderer.prompt(visual_states()[-1], ACTIONS, reply=True)
    assert next_position(policy.model, prompt, policy.device) < len(prompt)


@pytest.mark.parametrize("representation", ["selective", "full"])
def test_greedy_decoding_equals_full_forwards(make_vlm, representation) -> None:
    """Generated tokens sit at the positions the model gives them in one whole sequence."""
    policy = make_vlm(state_representation=representation)
    for state in visual_states()[1:]:
        prompt = policy.renderer.prompt(state, ACTIONS, reply=True)
        cached = policy._decode(prompt, 5)
        inputs = image_inputs([span.image for span in prompt.images], policy.device)
        ids, types = list(prompt.ids), prompt.token_types()
        for _ in range(5):
            with torch.no_grad():
                logits = policy.model(input_ids=torch.tensor([ids]), use_cache=False,
                                      mm_token_type_ids=torch.tensor([types]),
                                      **inputs).logits[0, -1]
            ids.append(int(logits.argmax()))
            types.append(0)
        naive = ids[len(prompt):]
        stop = next((i for i, t in enumerate(naive) if t in policy.stop_ids), len(naive))
        assert cached == naive[:stop]


def test_small_score_batches_and_one_candidate(make_vlm) -> None:
    state = visual_states()[1]
    whole = make_vlm().scores(state, ACTIONS)
    assert make_vlm(score_batch=2).scores(state, ACTIONS) == pytest.approx(whole, abs=1e-4)
    policy = make_vlm()
    assert policy.prior(state, ["go forward"]) == [1.0] and policy.stats.forwards == 0


def test_the_image_is_prefilled_once_per_state(make_vlm) -> None:
    policy = make_vlm()
    state = visual_states()[-1]
    prefix = policy.renderer.prefix(state)
    policy.prior(state, ACTIONS)  # describe (the prefix + its suffix), then the scoring prompt
    assert policy.stats.cache_misses == 1 and policy.stats.tokens_reused >= len(prefix)
    for ask in (lambda: policy.critic(state), lambda: policy.prior(state, ACTIONS[:3]),
                lambda: policy.respond(state, ACTIONS)):
        before = policy.stats.tokens_reused
        ask()
        assert policy.stats.tokens_reused - before >= len(prefix)  # image and all: cached
    assert policy.stats.cache_misses == 1
    # another frame with the same text is another prompt: from its image on, prefilled anew
    other = visual_states(seed=5)[-1]
    before = policy.stats.tokens_reused
    policy.critic(other)
    assert policy.stats.tokens_reused - before == prefix.images[-1].start


def test_a_child_reuses_its_parents_text_and_prefills_its_own_frame(make_vlm) -> None:
    policy = make_vlm()
    parent, child = visual_states()[1:]
    policy.prior(parent, ACTIONS)
    before = policy.stats.tokens_reused
    policy.critic(child)
    reused = policy.stats.tokens_reused - before
    assert reused >= policy.renderer.prefix(parent).images[-1].start


def test_describe_is_remembered_per_state_and_frame(make_vlm) -> None:
    policy = make_vlm()
    state = visual_states()[1]
    note = policy.describe(state)
    assert isinstance(note, str) and '"' not in note.replace('\\"', "")
    assert policy.describe(state) == note and policy.stats.describe_calls == 1
    policy.prior(state, ACTIONS)
    assert policy.stats.describe_calls == 1  # the prior used the remembered note
    assert make_vlm().describe(state) == note  # greedy: a fresh policy writes the same
    policy.describe(visual_states(seed=3)[1])  # same text, other frames: asked again
    assert policy.stats.describe_calls == 2
    memo = memoised(policy)
    assert isinstance(memo, DescribingMemoPolicy) and isinstance(memo, Describer)
    assert memo.describe(state) == note and memo.describe(state) == note
    assert memo.stats.memo_hits == 1 and policy.stats.describe_calls == 2


def test_critic_free_replies_and_their_counters(make_vlm) -> None:
    policy = make_vlm(max_new_tokens=4, text_proposals=2)
    state = visual_states()[-1]
    assert 0.0 < policy.critic(state) < 1.0
    reply, match = policy.respond(state, ACTIONS)
    assert match.action in ACTIONS
    if match.how == "fallback":  # a random model: the prior's argmax decides
        assert match.action == policy.act(state, ACTIONS)
    assert isinstance(policy.generate(state), str)
    proposals = policy.propose(state)
    assert len(proposals) == 2 and policy.propose(state) == proposals  # seeded by the state
    counted = policy.stats.as_dict()
    read = sum(counted[f"replies_{h}"] for h in ("json", "braced", "regex", "unparsed"))
    assert read == 1 + 1 + 2 * 2  # respond, generate, twice two proposals
    assert sum(counted[f"actions_{h}"] for h in ("exact", "normalised", "fuzzy",
                                                 "fallback")) == 1


def test_the_factory_builds_and_identifies_the_vlm_backend(tiny_vlm, loaded_vlm) -> None:
    assert isinstance(loaded_vlm, Policy) and isinstance(loaded_vlm, Describer)
    assert isinstance(loaded_vlm, GenerativePolicy)
    assert getattr(loaded_vlm, "prior_many", None) is None  # lockstep asks it one by one
    assert loaded_vlm.dtype == "float32"
    assert type(loaded_vlm.processor).__name__ == "ImageOnlyQwen2VLProcessor"
    identity = policy_identity(vlm_config(tiny_vlm))
    assert identity["model"] and identity == policy_identity(vlm_config(tiny_vlm))
    renderer = prompt_renderer(vlm_config(tiny_vlm, state_representation="full"))
    assert isinstance(renderer, MultimodalRenderer) and renderer.representation == "full"
    state = visual_states()[-1]
    assert len(renderer.prompt(state).images) == 3
    assert len(loaded_vlm.renderer.prompt(state).images) == 1
    assert not isinstance(MemoPolicy(loaded_vlm), Describer)  # a plain memo does not describe


def test_configs_the_backend_cannot_honour_are_one_line_errors(tiny_vlm) -> None:
    from mctsep.config import PolicyConfig
    from mctsep.policy.factory import make_policy

    with pytest.raises(PolicyError, match="needs policy.model"):
        make_policy(PolicyConfig(backend="vlm"))
    with pytest.raises(PolicyError, match="history_tokens"):
        make_policy(vlm_config(tiny_vlm, history_tokens=100))
    with pytest.raises(PolicyError, match="critic_model"):
        make_policy(vlm_config(tiny_vlm, critic_model=str(tiny_vlm)))


def test_frames_of_another_size_are_their_own_images(make_vlm) -> None:
    policy = make_vlm()
    small = State("go to the red ball", FIRST, frames=(frames(1, size=112)[0],))
    prompt = policy.renderer.prompt(small, ACTIONS)
    assert len(prompt.images) == 1
    assert policy.scores(small, ACTIONS) == pytest.approx(naive_scores(policy, small, ACTIONS),
                                                          abs=1e-4)
