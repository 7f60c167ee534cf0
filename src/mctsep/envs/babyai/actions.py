"""BabyAI's actions as text, and which of them do something in a given state.

The names and their order are BALROG's BabyAI text wrapper's (``BABYAI_ACTION_SPACE``), which
are minigrid's ``Actions`` 0-5 in words: turn left, turn right, go forward, pick up, drop,
toggle. minigrid's seventh action, ``done``, is left out: BabyAI's verifier ignores it unless
``BABYAI_DONE_ACTIONS`` is set (which ``levels.make_level`` refuses).

``effective`` lists, in that order, the actions that would change the state: minigrid accepts
every action in every state but silently does nothing for most of them (pick up with nothing in
front, go forward into a wall). A search that expands three children per node would spend them
on no-ops, and ALFWorld's admissible commands likewise list only what can happen. The rules are
minigrid's own ``MiniGridEnv.step`` and ``WorldObj.toggle``, read off the cell in front.
"""

from __future__ import annotations

from typing import Any

ACTION_NAMES: tuple[str, ...] = ("turn left", "turn right", "go forward", "pick up", "drop",
                                 "toggle")
ACTION_INDEX: dict[str, int] = {name: i for i, name in enumerate(ACTION_NAMES)}
NO_OP = 6  # minigrid's Actions.done: counts a step and changes nothing (no done actions here)

# One line per action for prompts, after BALROG's descriptions.
ACTION_HELP: dict[str, str] = {
    "turn left": "turn 90 degrees to the left, staying on the same cell",
    "turn right": "turn 90 degrees to the right, staying on the same cell",
    "go forward": "take one step forward",
    "pick up": "pick up the object 1 step forward (you can carry one object)",
    "drop": "drop the object you carry on the empty cell 1 step forward",
    "toggle": "open or close the door 1 step forward (a locked door needs the key of its "
              "colour), or open the box 1 step forward",
}


def effective(env: Any) -> list[str]:
    """The actions that change the state of the (unwrapped, reset) minigrid ``env``."""
    from minigrid.core.world_object import Door, Key, WorldObj

    front = env.grid.get(*env.front_pos)
    carrying = env.carrying
    out = ["turn left", "turn right"]
    if front is None or front.can_overlap():
        out.append("go forward")
    if front is not None and front.can_pickup() and carrying is None:
        out.append("pick up")
    if front is None and carrying is not None:
        out.append("drop")
    if front is not None and type(front).toggle is not WorldObj.toggle:
        locked = isinstance(front, Door) and front.is_locked
        if not locked or (isinstance(carrying, Key) and carrying.color == front.color):
            out.append("toggle")
    return out
