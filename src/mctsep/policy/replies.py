"""Reading a vision-language policy's free reply: (what_you_see, action), then an admissible action.

The paper's Multi-Modal Prompt asks for ``{"what_you_see": ..., "action": ...}``. A small or
untrained model writes that only roughly: prose around the object, single quotes, a missing
brace, or no JSON at all. So the reply is read leniently, in this order, and the first that
yields an action wins:

1. ``json``: the whole reply (stripped, a ```json fence removed) is a JSON object;
2. ``braced``: the first ``{...}`` in it that parses as a JSON object;
3. ``regex``: the keys' values found by pattern (quoted or not, up to the line's end);
4. ``unparsed``: no key found: the reply's first line is taken as the action, no note.

The action is then matched to the admissible set: ``exact`` (verbatim), ``normalised`` (equal up
to case, spacing and a trailing period: ``policy.matching.normalise``), ``fuzzy`` (rapidfuzz's
best ``fuzz.ratio`` over the normalised strings, at least ``FUZZY_THRESHOLD``; ties go to the
first admissible action), else ``fallback``: the caller's fallback action (the VLM policy passes
its prior's argmax, a scored choice that is always admissible), or the first admissible action.
Every outcome is counted in ``PolicyStats`` (``replies_*``, ``actions_*``), so a report can show
how often the reply was not JSON and how often the fallback decided.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

from rapidfuzz import fuzz, process

from mctsep.policy.base import PolicyStats
from mctsep.policy.matching import normalise
from mctsep.policy.multimodal import ACTION_KEY, NOTE_KEY

# rapidfuzz's ratio (0-100) of the normalised strings an action must reach to be matched: a
# typo or an inflection ("go forwards", "pickup") passes, another command does not
# ("turn left" vs "turn right" scores 63).
FUZZY_THRESHOLD = 80.0

ParseHow = Literal["json", "braced", "regex", "unparsed"]
MatchHow = Literal["exact", "normalised", "fuzzy", "fallback"]

_FENCE = re.compile(r"^```(?:json)?\s*|\s*```$", re.IGNORECASE)


def _value_pattern(key: str) -> re.Pattern[str]:
    # "key": "value" (escapes allowed), 'key': 'value', or key: value up to the line's end
    return re.compile(
        rf"""["']?{key}["']?\s*[:=]\s*(?:"((?:[^"\\]|\\.)*)"?|'([^']*)'?|([^\n,}}]*))""",
        re.IGNORECASE,
    )


_NOTE = _value_pattern(NOTE_KEY)
_ACTION = _value_pattern(ACTION_KEY)


@dataclass(frozen=True, slots=True)
class Reply:
    note: str | None
    action: str
    how: ParseHow


@dataclass(frozen=True, slots=True)
class ActionMatch:
    action: str  # an element of the admissible list, verbatim
    how: MatchHow
    score: float  # rapidfuzz ratio of the normalised strings (100 for exact and normalised)


def _from_object(data: Any) -> tuple[str | None, str] | None:
    """(note, action) from a decoded JSON value, or None when it has no action."""
    if not isinstance(data, dict):
        return None
    keys = {str(k).strip().lower(): v for k, v in data.items()}
    action = keys.get(ACTION_KEY)
    if action is None:
        return None
    note = keys.get(NOTE_KEY)
    return (None if note is None else str(note).strip()), str(action).strip()


def _first_object(text: str) -> tuple[str | None, str] | None:
    decoder = json.JSONDecoder()
    for start in (i for i, c in enumerate(text) if c == "{"):
        try:
            data, _ = decoder.raw_decode(text, start)
        except ValueError:
            continue
        found = _from_object(data)
        if found is not None:
            return found
    return None


def _pattern_value(pattern: re.Pattern[str], text: str) -> str | None:
    match = pattern.search(text)
    if match is None:
        return None
    quoted, single, bare = match.groups()
    if quoted is not None:
        try:
            return str(json.loads(f'"{quoted}"')).strip()
        except ValueError:
            return quoted.strip()
    return (single if single is not None else bare or "").strip()


def parse_reply(text: str) -> Reply:
    """(what_you_see, action) from a model's reply, as leniently as the module docstring says."""
    body = _FENCE.sub("", text.strip())
    try:
        found = _from_object(json.loads(body))
    except ValueError:
        found = None
    if found is not None:
        return Reply(*found, "json")
    found = _first_object(body)
    if found is not None:
        return Reply(*found, "braced")
    action = _pattern_value(_ACTION, body)
    if action:
        return Reply(_pattern_value(_NOTE, body), action, "regex")
    first_line = body.splitlines()[0].strip() if body else ""
    return Reply(None, first_line, "unparsed")


def match_action(
    action: str, admissible: Sequence[str], fallback: str | None = None,
    threshold: float = FUZZY_THRESHOLD,
) -> ActionMatch:
    """The admissible action ``action`` names (module docstring); ``fallback`` (default: the
    first admissible action) where none is close enough."""
    if not admissible:
        raise ValueError("match_action() needs at least one admissible action")
    stripped = action.strip()
    if stripped in admissible:
        return ActionMatch(stripped, "exact", 100.0)
    wanted = normalise(stripped)
    choices = [normalise(a) for a in admissible]
    if wanted in choices:
        return ActionMatch(admissible[choices.index(wanted)], "normalised", 100.0)
    best = process.extractOne(wanted, choices, scorer=fuzz.ratio) if wanted else None
    if best is not None and best[1] >= threshold:
        return ActionMatch(admissible[best[2]], "fuzzy", float(best[1]))
    chosen = fallback if fallback is not None else admissible[0]
    return ActionMatch(chosen, "fallback", float(best[1]) if best is not None else 0.0)


def count(stats: PolicyStats, reply: Reply | None = None, match: ActionMatch | None = None) -> None:
    """Add one reply's outcomes to ``stats`` (``replies_<how>``, ``actions_<how>``)."""
    if reply is not None:
        name = f"replies_{reply.how}"
        setattr(stats, name, getattr(stats, name) + 1)
    if match is not None:
        name = f"actions_{match.how}"
        setattr(stats, name, getattr(stats, name) + 1)


def read_reply(
    text: str, admissible: Sequence[str], stats: PolicyStats | None = None,
    fallback: str | None = None,
) -> tuple[Reply, ActionMatch]:
    """:func:`parse_reply` then :func:`match_action`, both counted in ``stats`` if given."""
    reply = parse_reply(text)
    match = match_action(reply.action, admissible, fallback)
    if stats is not None:
        count(stats, reply, match)
    return reply, match
