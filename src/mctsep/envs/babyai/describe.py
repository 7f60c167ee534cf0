"""What the agent sees, in words: BabyAI-Text's description of the egocentric view.

BALROG's BabyAI text mode shows an LLM the ``descriptions`` of BabyAI-Text (Carta et al.,
2023, "Grounding LLMs in interactive environments with online RL"), computed from minigrid's
partial view: the 7 x 7 cells in front of the agent (``gen_obs()["image"]``, indexed [x][y],
the agent at x = 3, y = 6 facing y = 0; cells hidden behind walls or closed doors are
"unseen"). minigrid 3.2.0 does not ship that text, so this module computes it with BabyAI-Text's
rules:

* ``You carry a <colour> <type>`` when the agent holds an object (minigrid draws it on the
  agent's cell of the view);
* the nearest wall straight ahead, to the left and to the right, scanning the agent's column
  and row outwards past empty and unseen cells and stopping at the first thing there:
  ``You see a wall 2 steps forward`` / ``... 1 step left`` (only if that thing is a wall);
* every other visible object (key, ball, box, door, goal, lava, floor), column by column from
  left to right and within a column from far to near: ``You see a red ball 1 step left and
  3 steps forward``, ``You see a green key 2 steps forward`` (straight ahead),
  ``You see a closed blue door 2 steps right`` (beside the agent). Doors carry their state:
  open, closed or locked.

Two differences, both in wording only: a door that is open reads "an open ... door" (BabyAI-Text
writes "a open"), and a view with nothing to say reads "You see nothing but empty floor"
(BabyAI-Text gives an empty list). BALROG strips the leading "You see " from each line; the
sentences are kept whole here, which reads better to a small model and names what they are.
"""

from __future__ import annotations

from typing import Any

AGENT_X, AGENT_Y = 3, 6  # the agent's cell in minigrid's 7 x 7 egocentric view
NOTHING = "You see nothing but empty floor"

# minigrid.core.constants.OBJECT_TO_IDX: 0 unseen, 1 empty, 2 wall, 4 door; 5-7 can be carried
_UNSEEN, _EMPTY, _WALL, _DOOR = 0, 1, 2, 4
_CARRIABLE = (5, 6, 7)


def _steps(n: int, where: str) -> str:
    return f"{n} step{'s' if n > 1 else ''} {where}"


def carrying_line(image: Any) -> str | None:
    """``You carry a red ball`` when the view shows an object on the agent's cell, else None."""
    from minigrid.core.constants import IDX_TO_COLOR, IDX_TO_OBJECT

    kind, colour, _ = (int(v) for v in image[AGENT_X][AGENT_Y])
    if kind in _CARRIABLE:
        return f"You carry a {IDX_TO_COLOR[colour]} {IDX_TO_OBJECT[kind]}"
    return None


def _wall(image: Any, dx: int, dy: int, where: str) -> str | None:
    """The wall first met from the agent along (dx, dy), if the first thing met is a wall."""
    width, height = len(image), len(image[0])
    x, y, n = AGENT_X + dx, AGENT_Y + dy, 1
    while 0 <= x < width and 0 <= y < height:
        kind = int(image[x][y][0])
        if kind not in (_UNSEEN, _EMPTY):
            return f"You see a wall {_steps(n, where)}" if kind == _WALL else None
        x, y, n = x + dx, y + dy, n + 1
    return None


def _object(kind: int, colour: int, state: int) -> str:
    from minigrid.core.constants import IDX_TO_COLOR, IDX_TO_OBJECT, STATE_TO_IDX

    name = f"{IDX_TO_COLOR[colour]} {IDX_TO_OBJECT[kind]}"
    if kind != _DOOR:
        return f"a {name}"
    word = {idx: word for word, idx in STATE_TO_IDX.items()}[state]
    return f"{'an' if word == 'open' else 'a'} {word} {name}"


def _place(x: int, y: int) -> str:
    across = x - AGENT_X
    ahead = AGENT_Y - y
    side = _steps(abs(across), "right" if across > 0 else "left") if across else ""
    if not across:
        return _steps(ahead, "forward")
    if not ahead:
        return side
    return f"{side} and {_steps(ahead, 'forward')}"


def describe(image: Any) -> list[str]:
    """BabyAI-Text's description lines of one egocentric view (``gen_obs()["image"]``)."""
    lines: list[str] = []
    carried = carrying_line(image)
    if carried:
        lines.append(carried)
    for dx, dy, where in ((0, -1, "forward"), (-1, 0, "left"), (1, 0, "right")):
        wall = _wall(image, dx, dy, where)
        if wall:
            lines.append(wall)
    for x in range(len(image)):
        for y in range(len(image[0])):
            kind, colour, state = (int(v) for v in image[x][y])
            if kind in (_UNSEEN, _EMPTY, _WALL) or (x, y) == (AGENT_X, AGENT_Y):
                continue
            lines.append(f"You see {_object(kind, colour, state)} {_place(x, y)}")
    return lines or [NOTHING]
