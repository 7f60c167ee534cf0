"""HFPolicy on a tiny random Llama: exactness against naive scoring, cache reuse, protocol."""

from __future__ import annotations

import math

import pytest
import torch

from mctsep.policy.backends.hf.policy import HFPolicy
from mctsep.policy.base import GenerativePolicy, Policy, greedy
from mctsep.policy.prompts import CRITIC_QUESTION
from tests.policy.helpers import CANDIDATES, states, tiny_llama


def naive_scores(policy: HFPolicy, state, candidates) -> list[float]:
    """One full forward per candidate over prompt + continuation, no cache at all."""
    prompt = policy.renderer.prompt_ids(state, candidates)
    out = []
    for candidate in candidates:
        cont = policy.renderer.continuation_ids(candidate)
        ids = torch.tensor([prompt + cont])
        with torch.no_grad():
            logp = policy.model(ids, use_cache=False).logits[0].float().log_softmax(-1)
        total = sum(float(logp[len(prompt) - 1 + j, t]) for j, t in enumerate(cont))
        out.append(total if policy.action_score == "sum" else total / len(cont))
    return out


def softmax(xs: list[float]) -> list[float]:
    top = max(xs)
    ws = [math.exp(x - top) for x in xs]
    return [w / sum(ws) for w in ws]


@pytest.fixture(params=["packed", "batched"])
def policy(request, tiny_model, tiny_tokenizer) -> HFPolicy:
    return HFPolicy(tiny_model, tiny_tokenizer, scoring=request.param)


def test_prior_equals_naive_full_forward_per_candidate(policy):
    for state in states()[:4]:
        expected = naive_scores(policy, state, CANDIDATES)
        assert policy.scores(state, CANDIDATES) == pytest.approx(expected, abs=1e-4)
        probs = policy.prior(state, CANDIDATES)
        assert probs == pytest.approx(softmax(expected), abs=1e-4)
        assert sum(probs) == pytest.approx(1.0, abs=1e-9)
    # Peaked random weights: the candidates really are told apart.
    assert max(probs) - min(probs) > 0.01


def test_sum_scoring_is_the_actions_log_probability(tiny_model, tiny_tokenizer):
    """action_score="sum": pi(a|s) from the whole action's log-probability, not its mean."""
    policy = HFPolicy(tiny_model, tiny_tokenizer, action_score="sum")
    state = states()[1]
    lengths = [len(policy.renderer.continuation_ids(c)) for c in CANDIDATES]
    assert len(set(lengths)) > 1  # the two scores differ only where lengths do
    mean = naive_scores(HFPolicy(tiny_model, tiny_tokenizer, action_score="mean"), state,
                        CANDIDATES)
    summed = [m * n for m, n in zip(mean, lengths, strict=True)]
    assert policy.scores(state, CANDIDATES) == pytest.approx(summed, abs=1e-3)
    assert policy.prior(state, CANDIDATES) == pytest.approx(softmax(summed), abs=1e-4)
    pairs = policy.action_logprobs(state, CANDIDATES)
    assert [n for _, n in pairs] == lengths
    with pytest.raises(ValueError, match="action_score"):
        HFPolicy(tiny_model, tiny_tokenizer, action_score="max")


def test_packed_and_batched_layouts_agree_with_small_chunks(tiny_model, tiny_tokenizer):
    state = states()[2]
    packed = HFPolicy(tiny_model, tiny_tokenizer, scoring="packed", score_batch=4)
    batched = HFPolicy(tiny_model, tiny_tokenizer, scoring="batched", score_batch=3)
    expected = naive_scores(packed, state, CANDIDATES)
    assert packed.scores(state, CANDIDATES) == pytest.approx(expected, abs=1e-4)
    assert batched.scores(state, CANDIDATES) == pytest.approx(expected, abs=1e-4)


def test_child_prefills_only_tokens_beyond_the_parents_prefix(policy):
    chain = states()
    policy.prior(chain[0], CANDIDATES)
    for parent, child in zip(chain, chain[1:], strict=False):
        before = policy.stats.tokens_prefilled
        probs = policy.prior(child, CANDIDATES)
        new = policy.stats.tokens_prefilled - before
        prompt = policy.renderer.prompt_ids(child, CANDIDATES)
        assert new == len(prompt) - len(policy.renderer.prefix_ids(parent))
        if child.depth in (3, len(chain) - 1):  # spot checks: naive scoring is the slow part
            fresh = softmax(naive_scores(policy, child, CANDIDATES))
            assert probs == pytest.approx(fresh, abs=1e-4)


def test_siblings_share_the_parent_prefix_and_repeat_calls_prefill_nothing(policy):
    root = states()[1]
    policy.prior(root, CANDIDATES)
    left = root.child("go to bed 1", "You arrive at bed 1. On the bed 1, you see a book 1.")
    right = root.child("look", "You are facing the desk 1.")
    policy.prior(left, CANDIDATES)
    before = policy.stats.tokens_prefilled
    policy.prior(right, CANDIDATES)
    new = policy.stats.tokens_prefilled - before
    # At most what lies beyond the parent's prefix (the sibling also shares the turn glue).
    beyond_parent = len(policy.renderer.prompt_ids(right, CANDIDATES)) - len(
        policy.renderer.prefix_ids(root)
    )
    assert 0 < new <= beyond_parent
    before = policy.stats.tokens_prefilled
    again = policy.prior(right, CANDIDATES)
    assert policy.stats.tokens_prefilled == before
    assert again == pytest.approx(softmax(naive_scores(policy, right, CANDIDATES)), abs=1e-4)


def test_lru_keeps_the_cache_bounded(tiny_model, tiny_tokenizer):
    policy = HFPolicy(tiny_model, tiny_tokenizer, cache_entries=3)
    for state in states():
        policy.prior(state, CANDIDATES)
    assert len(policy.cache) == 3
    assert policy.cache.evictions > 0
    # An evicted state is recomputed from its longest cached relative, still exactly.
    probs = policy.prior(states()[1], CANDIDATES)
    assert probs == pytest.approx(softmax(naive_scores(policy, states()[1], CANDIDATES)), abs=1e-4)


def test_history_window_scores_stay_exact(tiny_model, tiny_tokenizer):
    policy = HFPolicy(tiny_model, tiny_tokenizer, history_window=2)
    few = CANDIDATES[:4]
    for state in states()[:5]:
        probs = policy.prior(state, few)
        assert probs == pytest.approx(softmax(naive_scores(policy, state, few)), abs=1e-4)
    # Past the window edge the system prompt + first observation are still reused.
    assert policy.stats.tokens_reused >= len(policy.renderer.prefix_ids(states()[0]))


def test_act_is_the_argmax_and_ties_go_first(policy):
    state = states()[2]
    probs = policy.prior(state, CANDIDATES)
    best = max(range(len(probs)), key=probs.__getitem__)
    assert policy.act(state, CANDIDATES) == CANDIDATES[best]
    assert greedy([0.2, 0.4, 0.4], ["a", "b", "c"]) == "b"
    # Duplicates score identically; the first copy wins.
    twice = [CANDIDATES[3], CANDIDATES[3]]
    assert policy.prior(state, twice) == pytest.approx([0.5, 0.5])


def test_single_and_empty_candidate_lists(policy):
    assert policy.prior(states()[0], ["look"]) == [1.0]
    assert policy.stats.forwards == 0 and policy.stats.prior_calls == 1
    with pytest.raises(ValueError):
        policy.prior(states()[0], [])


def test_critic_is_normalised_yes_versus_no(tiny_model, tiny_tokenizer):
    policy = HFPolicy(tiny_model, tiny_tokenizer)
    state = states()[3]
    value = policy.critic(state)
    ids = policy.renderer.prompt_ids(state, None, question=CRITIC_QUESTION)
    with torch.no_grad():
        probs = policy.model(torch.tensor([ids])).logits[0, -1].float().softmax(-1)

    def first_ids(words):
        return {tiny_tokenizer.encode(w, add_special_tokens=False)[0] for w in words}

    yes = sum(float(probs[i]) for i in first_ids(["yes", "Yes"]))
    no = sum(float(probs[i]) for i in first_ids(["no", "No"]))
    assert value == pytest.approx(yes / (yes + no), abs=1e-5)
    assert policy.stats.critic_calls == 1
    # The critic prompt extends the state's prefix, so prior() afterwards reuses it.
    before = policy.stats.tokens_prefilled
    policy.prior(state, CANDIDATES)
    assert 0 < policy.stats.tokens_prefilled - before <= len(policy.renderer.suffix_ids(CANDIDATES))


def test_separate_critic_model(tiny_model, tiny_tokenizer):
    other = HFPolicy(tiny_llama(len(tiny_tokenizer), seed=1), tiny_tokenizer)
    policy = HFPolicy(tiny_model, tiny_tokenizer, critic_policy=other)
    state = states()[1]
    assert policy.critic(state) == pytest.approx(other.critic(state))
    assert policy.critic(state) != pytest.approx(HFPolicy(tiny_model, tiny_tokenizer).critic(state))


def test_generate_is_greedy_and_matches_an_uncached_loop(tiny_model, tiny_tokenizer):
    policy = HFPolicy(tiny_model, tiny_tokenizer, max_new_tokens=6)
    state = states()[2]
    policy.prior(state, CANDIDATES)  # warm the cache: generation must reuse it correctly
    text = policy.generate(state)
    ids = policy.renderer.prompt_ids(state, None)
    stop = set(policy.renderer.stop_ids)
    new: list[int] = []
    for _ in range(6):
        with torch.no_grad():
            nxt = int(policy.model(torch.tensor([ids + new])).logits[0, -1].argmax())
        new.append(nxt)
        if nxt in stop:
            break
    expected = tiny_tokenizer.decode([t for t in new if t not in stop], skip_special_tokens=True)
    assert text == expected.strip()
    assert policy.stats.generate_calls == 1
    assert 0 < policy.stats.tokens_generated <= 6


def test_proposals_are_the_greedy_reply_then_samples_fixed_by_the_state(tiny_model,
                                                                        tiny_tokenizer):
    policy = HFPolicy(tiny_model, tiny_tokenizer, max_new_tokens=5, text_proposals=4)
    state, other = states()[2], states()[3]
    torch.manual_seed(123)
    before = torch.rand(1)
    torch.manual_seed(123)
    first = policy.propose(state)
    assert torch.rand(1) == before  # the global RNG is left where it was
    assert len(first) == 4 and first[0] == policy.generate(state)
    assert policy.propose(state) == first  # the same state, the same proposals
    assert len(set(first[1:])) > 1  # samples from a random model differ from one another
    assert policy.propose(other) != first
    assert HFPolicy(tiny_model, tiny_tokenizer, text_proposals=0).propose(state) == []
    assert HFPolicy(tiny_model, tiny_tokenizer, max_new_tokens=5,
                    text_proposals=1).propose(state) == first[:1]


def test_counters_and_protocols(policy):
    assert isinstance(policy, Policy)
    assert isinstance(policy, GenerativePolicy)
    policy.prior(states()[0], CANDIDATES)
    policy.act(states()[0], CANDIDATES)
    stats = policy.stats.as_dict()
    assert stats["prior_calls"] == 2 and stats["calls"] == 2
    assert stats["tokens_prefilled"] == len(policy.renderer.prompt_ids(states()[0], CANDIDATES))
    assert stats["cache_hits"] == 1 and stats["cache_misses"] == 1
    policy.stats.reset()
    assert policy.stats.calls == 0


def test_dtype_as_it_ran_is_reported_and_recorded_by_evaluation(tiny_tokenizer, tmp_path):
    from mctsep.evaluate import evaluate
    from tests.test_eval import TASKS, FakeEnv

    half = HFPolicy(tiny_llama(len(tiny_tokenizer)).to(torch.bfloat16), tiny_tokenizer)
    assert half.dtype == "bfloat16"
    report = evaluate(TASKS[:1], FakeEnv(), half, tmp_path, max_steps=2)
    assert report["meta"]["dtype"] == "bfloat16"


def test_shared_prefixes_are_fed_once_with_equal_scores(tiny_model, tiny_tokenizer):
    shared = HFPolicy(tiny_model, tiny_tokenizer)
    apart = HFPolicy(tiny_model, tiny_tokenizer)
    apart.share_prefixes = False
    for state in states():
        got, want = shared.scores(state, CANDIDATES), apart.scores(state, CANDIDATES)
        assert got == pytest.approx(want, rel=1e-6, abs=1e-5)  # float32 rounding of ~50
        assert got == pytest.approx(naive_scores(shared, state, CANDIDATES), abs=1e-4)
    # "go to ..." and "... drawer 1" are fed once: fewer scored tokens than one copy each
    assert 0 < shared.stats.tokens_scored < apart.stats.tokens_scored
