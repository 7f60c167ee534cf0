"""Many prompts in one forward (policy/backends/hf/batched.py): the same priors and critic
answers as one prompt at a time, whatever the prefix cache holds of each, and the same cache
afterwards."""

from __future__ import annotations

import pytest

from mctsep.policy.backends.hf.batched import candidate_trie
from mctsep.policy.backends.hf.policy import HFPolicy
from tests.policy.helpers import CANDIDATES, states


def test_trie_shares_prefixes_and_reads_every_next_token():
    conts = [[5, 6, 7], [5, 6, 8], [5, 9], [4]]
    trie = candidate_trie(conts)
    assert trie.inputs == [5, 6] and trie.parent == [-1, 0] and trie.depth == [0, 1]
    # each candidate reads len - 1 targets; [4] reads none (its only token is scored elsewhere)
    assert sorted(trie.reads) == [(0, 0, 6), (0, 1, 7), (1, 0, 6), (1, 1, 8), (2, 0, 9)]
    assert trie.ancestry().tolist() == [[True, False], [True, True]]
    apart = candidate_trie(conts, share=False)
    assert apart.inputs == [5, 6, 5, 6, 5] and apart.parent == [-1, 0, -1, 2, -1]


@pytest.mark.parametrize("action_score", ["sum", "mean"])
def test_prior_many_equals_prior_one_by_one(tiny_model, tiny_tokenizer, action_score):
    alone = HFPolicy(tiny_model, tiny_tokenizer, action_score=action_score)
    together = HFPolicy(tiny_model, tiny_tokenizer, action_score=action_score)
    s = states()
    # warm the cache unevenly: one whole prompt cached (exact hit), one parent (partial), none
    together.prior(s[2], CANDIDATES)
    together.prior(s[3], CANDIDATES)
    asks = [(s[2], CANDIDATES), (s[4], CANDIDATES), (s[0], CANDIDATES[:3]),
            (s[5], CANDIDATES[:1]), (s[6], CANDIDATES[2:])]
    forwards = together.stats.forwards
    got = together.prior_many(asks)
    assert together.stats.forwards == forwards + 1  # all of them in one forward
    want = [alone.prior(state, cands) for state, cands in asks]
    for g, w in zip(got, want, strict=True):
        assert g == pytest.approx(w, abs=1e-5)
    # the prompts were cached as the one-prompt path caches them: asking again prefills nothing
    before = together.stats.tokens_prefilled
    assert together.prior(s[4], CANDIDATES) == pytest.approx(want[1], abs=1e-5)
    assert together.stats.tokens_prefilled == before


def test_critic_many_equals_critic_one_by_one(tiny_model, tiny_tokenizer):
    alone = HFPolicy(tiny_model, tiny_tokenizer)
    together = HFPolicy(tiny_model, tiny_tokenizer)
    together.critic(states()[1])
    got = together.critic_many(states())
    assert got == pytest.approx([alone.critic(s) for s in states()], abs=1e-5)
    assert together.stats.critic_calls == 1 + len(states())
