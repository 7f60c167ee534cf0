"""WebShop's action strings: ``search[...]`` and ``click[...]``, parsed as its code parses them.

Apart from the engine so that the expert (which writes actions) and the engine (which reads
them) share them without importing each other.
"""

from __future__ import annotations

import re

SEARCH_FORM = "search[{}]"
_ACTION = re.compile(r"(.+)\[(.+)\]")  # engine.parse_action


def parse_action(action: str) -> tuple[str, str | None]:
    """WebShop's ``parse_action``: ``name[arg]`` -> (name, arg), else (action, None)."""
    match = re.match(_ACTION, action)
    if match is None:
        return action, None
    return match.group(1), match.group(2)


def search_action(text: str) -> str:
    """``search[<text>]`` lower-cased, with brackets and newlines (which WebShop's action parser
    would mis-split) turned into spaces only when they would break the parse."""
    query = text.lower()
    if parse_action(f"search[{query}]") != ("search", query):
        query = re.sub(r"[\[\]\n\r]", " ", query)
    return f"search[{query}]"
