"""policy.replies on hand-written replies: each way a reply is read, each way its action is
matched, and the counters a report reads."""

from __future__ import annotations

import pytest

from mctsep.policy.base import PolicyStats
from mctsep.policy.multimodal import reply_text
from mctsep.policy.replies import match_action, parse_reply, read_reply

ACTIONS = ["turn left", "turn right", "go forward", "pick up", "toggle"]


@pytest.mark.parametrize(("text", "note", "action", "how"), [
    ('{"what_you_see": "a red ball 2 steps ahead", "action": "go forward"}',
     "a red ball 2 steps ahead", "go forward", "json"),
    ('```json\n{"action": "toggle", "what_you_see": "a closed door"}\n```',
     "a closed door", "toggle", "json"),
    ('{"What_You_See": "", "Action": "pick up"}', "", "pick up", "json"),
    ('Sure! Here is my answer: {"what_you_see": "a wall", "action": "turn left"} Good luck.',
     "a wall", "turn left", "braced"),
    ('{broken {"what_you_see": "key", "action": "pick up"}', "key", "pick up", "braced"),
    ('{"what_you_see": "a \\"quoted\\" ball", "action": "go forward"',  # no closing brace
     'a "quoted" ball', "go forward", "regex"),
    ("{'what_you_see': 'grey box', 'action': 'turn right'}", "grey box", "turn right", "regex"),
    ("what_you_see: a purple key\naction: pick up", "a purple key", "pick up", "regex"),
    ("go forward\nbecause the ball is ahead", None, "go forward", "unparsed"),
    ("", None, "", "unparsed"),
])
def test_replies_are_read_leniently(text, note, action, how) -> None:
    reply = parse_reply(text)
    assert (reply.note, reply.action, reply.how) == (note, action, how)


def test_the_reply_the_prompts_write_reads_back() -> None:
    text = reply_text('a "red" ball\nahead', "go forward")
    assert parse_reply(text) == parse_reply(text) and parse_reply(text).how == "json"
    assert (parse_reply(text).note, parse_reply(text).action) == ('a "red" ball\nahead',
                                                                  "go forward")


@pytest.mark.parametrize(("action", "matched", "how"), [
    ("go forward", "go forward", "exact"),
    ("  Go  Forward. ", "go forward", "normalised"),
    ("go forwards", "go forward", "fuzzy"),
    ("pickup", "pick up", "fuzzy"),
    ("dance", "turn left", "fallback"),  # no fallback given: the first admissible action
    ("", "turn left", "fallback"),
])
def test_actions_are_matched_to_the_admissible_set(action, matched, how) -> None:
    found = match_action(action, ACTIONS)
    assert (found.action, found.how) == (matched, how)
    assert found.action in ACTIONS


def test_a_near_miss_between_two_commands_is_not_a_match() -> None:
    assert match_action("turn", ACTIONS, fallback="toggle").how == "fallback"
    assert match_action("turn", ACTIONS, fallback="toggle").action == "toggle"
    with pytest.raises(ValueError):
        match_action("go", [])


def test_every_outcome_is_counted() -> None:
    stats = PolicyStats()
    for text in ['{"what_you_see": "x", "action": "toggle"}',
                 'ok {"what_you_see": "x", "action": "Toggle"}',
                 "action: go forwards",
                 "moonwalk"]:
        read_reply(text, ACTIONS, stats, fallback="pick up")
    counted = stats.as_dict()
    assert [counted[f"replies_{h}"] for h in ("json", "braced", "regex", "unparsed")] == [1] * 4
    assert [counted[f"actions_{h}"] for h in ("exact", "normalised", "fuzzy", "fallback")] == \
        [1] * 4
    assert counted["calls"] == 0  # reading replies is not a model call
