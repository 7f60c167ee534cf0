from __future__ import annotations

import subprocess
import sys

import pytest

from mctsep.core.state import State
from mctsep.policy.base import Policy, PolicyStats, greedy


def test_importing_the_policy_protocol_does_not_import_torch_or_transformers():
    code = (
        "import sys, mctsep.policy, mctsep.policy.base; "
        "heavy = [m for m in ('torch', 'transformers') if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_a_plain_fake_satisfies_the_protocol():
    class Uniform:
        def prior(self, state, candidates):
            return [1 / len(candidates)] * len(candidates)

        def act(self, state, candidates):
            return greedy(self.prior(state, candidates), candidates)

        def critic(self, state):
            return 0.5

    fake = Uniform()
    assert isinstance(fake, Policy)
    assert fake.act(State("g", "o"), ["a", "b"]) == "a"


def test_greedy_takes_the_first_maximum():
    assert greedy([0.1, 0.7, 0.7], ["a", "b", "c"]) == "b"
    with pytest.raises(ValueError):
        greedy([], [])


def test_stats_sum_calls_and_reset():
    stats = PolicyStats(prior_calls=3, critic_calls=2, generate_calls=1, tokens_prefilled=9)
    assert stats.calls == 6
    assert stats.as_dict()["tokens_prefilled"] == 9
    stats.reset()
    assert stats.as_dict() == {**PolicyStats().as_dict()}
