"""Memoisation for textworld's PDDL engine: same text, several times faster.

Profiling a random walk on real ALFWorld games shows ~90% of a step inside textworld's grammar
(``textgen``): every admissible command and every feedback line re-parses its template string
with TatSu, re-parses the conjunctive queries of conditional symbols, and deep-copies the
derivation context (entity infos and variable mappings) at every symbol. All three are pure
functions of their inputs, so:

- template parses are memoised per string and handed out as deep copies (the cached symbols have
  empty contexts, so the copy is cheap);
- conjunctive-query parses are memoised per string (``Rule`` objects are only read);
- context copies copy the two dicts that derivations extend (``variables``, ``mapping``) instead
  of deep-copying the entity infos and variables in them, which nothing mutates.

Loading a game translates its PDDL problem four times (``load`` and ``reset`` each build a
``PddlState``, which calls fast-downward's ``pddl2sas`` twice); the translation is a pure function
of (domain, problem, options) and its result is only read, so the last few are memoised: a reset
of a loaded game, e.g. the replay fallback of ``restore``, no longer re-translates.

textworld has no hook for this, hence a patch; it is opt-out (``MCTSEP_ENGINE_SPEEDUPS=0``) and
tests/envs/test_engine_speedups.py checks that patched and unpatched engines print identical
observations and admissible commands along random walks on real games.
"""

from __future__ import annotations

import copy
import os
from functools import lru_cache

_installed = False


def enabled() -> bool:
    return os.environ.get("MCTSEP_ENGINE_SPEEDUPS", "1") != "0"


def install() -> None:
    """Patch textworld's grammar once per process (idempotent; a no-op when disabled)."""
    global _installed
    if _installed or not enabled():
        return
    import fast_downward
    from textworld.envs.pddl import textgen
    from textworld.logic import Rule

    translate = fast_downward.pddl2sas

    @lru_cache(maxsize=4)
    def pddl2sas(domain: str, problem: str, verbose: bool = False, optimize: bool = False):
        return translate(domain, problem, verbose=verbose, optimize=optimize)

    fast_downward.pddl2sas = pddl2sas

    parse = textgen._parse_and_convert

    @lru_cache(maxsize=8192)
    def _parsed(text: str, rule_name: str, trace: bool) -> object:
        return parse(text, rule_name=rule_name, trace=trace)

    def parse_and_convert(text: str, rule_name: str = "symbols", trace: bool = False):
        return copy.deepcopy(_parsed(text, rule_name, trace))

    parse_query = Rule.parse_conjunctive_query

    @lru_cache(maxsize=8192)
    def parse_conjunctive_query(expr: str) -> Rule:
        return parse_query(expr)

    def copy_context(context: dict) -> dict:
        return {
            "state": context["state"],
            "facts": context["facts"],
            "variables": dict(context["variables"]),
            "mapping": dict(context["mapping"]),
            "entity_infos": context["entity_infos"],
        }

    textgen._parse_and_convert = parse_and_convert
    textgen.copy_context = copy_context
    textgen.Rule = _RuleProxy(parse_conjunctive_query)
    _installed = True


class _RuleProxy:
    """Stands in for ``Rule`` inside textgen, which only calls ``parse_conjunctive_query``."""

    def __init__(self, parse_conjunctive_query) -> None:
        self.parse_conjunctive_query = parse_conjunctive_query
