"""The model: action priors, greedy action, critic. Knows prompts and models, never trees.

Importing this package is cheap (no torch, no transformers): ``search/`` uses the protocol from
``mctsep.policy.base``; ``policy.factory.make_policy`` builds the configured backend (the
transformers one: ``policy.backends.hf``, with model loading and the GGUF conversion).
"""

from mctsep.policy.base import (
    Describer,
    GenerativePolicy,
    Policy,
    PolicyError,
    PolicyStats,
    greedy,
)
from mctsep.policy.matching import CommandMatch, nearest_command
from mctsep.policy.prompts import SYSTEM_PROMPT, PromptRenderer, messages

__all__ = [
    "SYSTEM_PROMPT",
    "CommandMatch",
    "Describer",
    "GenerativePolicy",
    "Policy",
    "PolicyError",
    "PolicyStats",
    "PromptRenderer",
    "greedy",
    "messages",
    "nearest_command",
]
