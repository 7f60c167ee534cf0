"""The BabyAI levels this environment plays, easiest first, and how one is built from minigrid.

Five levels of minigrid's BabyAI (Chevalier-Boisvert et al., 2019), chosen so that each adds one
competence to the one before, as the BabyAI paper orders them (its level names are the report's
columns, ``TASK_TYPES``):

    GoToRedBallGrey  one 8x8 room, 7 grey distractors: go to the red ball (no language to parse)
    GoToLocal        one room, 8 distractors of any colour: go to the object the mission names
    PickupLoc        one room: pick up an object, sometimes named by where it is ("on your left")
    PutNextLocal     one room: pick up one object and drop it next to another (two objects)
    Open             3x3 rooms joined by doors: open a door, which may be in another room

minigrid's own BabyAI bot (``minigrid.utils.baby_ai_bot``) solves all five (its docstring names
the four bonus levels it cannot solve; none is here), so every task has an expert plan.

The engine talks to the level's unwrapped gymnasium env (``gymnasium.make(id).unwrapped``):
none of gymnasium's checking wrappers is needed, and the bare env is what ``copy.deepcopy``
snapshots and what the bot reads. minigrid and gymnasium are imported on first use, so
importing this package (registering ``babyai``) costs nothing.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from typing import Any

from mctsep.core.errors import EnvError


@dataclass(frozen=True, slots=True)
class Level:
    """One BabyAI level: its gymnasium id and the short name reports use."""

    gym_id: str
    name: str


LEVELS: tuple[Level, ...] = (
    Level("BabyAI-GoToRedBallGrey-v0", "GoToRedBallGrey"),
    Level("BabyAI-GoToLocal-v0", "GoToLocal"),
    Level("BabyAI-PickupLoc-v0", "PickupLoc"),
    Level("BabyAI-PutNextLocal-v0", "PutNextLocal"),
    Level("BabyAI-Open-v0", "Open"),
)
TASK_TYPES: tuple[str, ...] = tuple(level.name for level in LEVELS)
BY_GYM_ID: dict[str, Level] = {level.gym_id: level for level in LEVELS}

# Big enough that minigrid itself never truncates an episode: the engine counts steps and ends
# an episode at its own max_steps (the level's own horizon, 64 to 576 steps, is BabyAI's
# training budget, not this environment's cap).
UNCAPPED = 1_000_000


def minigrid_version() -> str:
    import minigrid

    return str(minigrid.__version__)


def make_level(gym_id: str) -> Any:
    """A fresh, un-reset BabyAI env (the unwrapped minigrid ``RoomGridLevel``).

    ``max_steps`` is fixed to ``UNCAPPED`` so that minigrid never truncates before the engine's
    own cap; it does not change how a level is generated.
    """
    import gymnasium
    import minigrid  # noqa: F401  (importing minigrid registers the BabyAI ids)
    from minigrid.envs.babyai.core import verifier

    if verifier.use_done_actions:
        raise EnvError("BABYAI_DONE_ACTIONS is set: minigrid's verifier then wants a 'done' "
                       "action after each mission, which this environment does not offer; "
                       "unset it")
    return gymnasium.make(gym_id, max_steps=UNCAPPED).unwrapped


def reset_level(env: Any, seed: int) -> dict[str, Any]:
    """``env.reset(seed=seed)``, quietly: minigrid prints every rejected layout ("Sampling
    rejected: ...") to stdout while it generates a level, which would garble CLI output."""
    with contextlib.redirect_stdout(io.StringIO()):
        obs, _info = env.reset(seed=seed)
    return obs
