"""Mapping free text from the model to an admissible command.

Generated text ("Go to the desk 1.") rarely equals a command verbatim. ``nearest_command`` picks
the closest admissible one and says whether it had to, so callers can count or log mappings
(a policy that always needs mapping is not following the prompt).
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Sequence
from dataclasses import dataclass

_SPACE = re.compile(r"\s+")


def normalise(text: str) -> str:
    """Lower case, single spaces, no surrounding whitespace or trailing period."""
    return _SPACE.sub(" ", text).strip().strip(".").strip().lower()


@dataclass(frozen=True, slots=True)
class CommandMatch:
    command: str  # an element of the admissible list, verbatim
    mapped: bool  # False when ``text`` already was that command (up to case and spacing)
    score: float  # difflib similarity of the normalised strings, 1.0 for an exact match


def nearest_command(text: str, admissible: Sequence[str]) -> CommandMatch:
    """The admissible command closest to ``text`` (difflib ratio; ties: first in the list)."""
    if not admissible:
        raise ValueError("nearest_command() needs at least one admissible command")
    wanted = normalise(text)
    for command in admissible:
        if normalise(command) == wanted:
            return CommandMatch(command, mapped=False, score=1.0)
    best, best_score = admissible[0], -1.0
    for command in admissible:
        score = difflib.SequenceMatcher(None, wanted, normalise(command)).ratio()
        if score > best_score:
            best, best_score = command, score
    return CommandMatch(best, mapped=True, score=best_score)
