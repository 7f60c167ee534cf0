"""The expert: minigrid's BabyAI bot, played from the task's start on a fresh copy of the level.

``minigrid.utils.baby_ai_bot.BabyAIBot`` is the planner BabyAI's own demonstrations come from:
it keeps a stack of subgoals (go next to, open, pick up, drop, explore) and reads the true
grid as the agent uncovers it. It is run on its own env, reset to the task's seed, so the
engine's state is never touched; its actions become the text actions of ``actions.py``.
"""

from __future__ import annotations

from typing import Any

from mctsep.envs.babyai.actions import ACTION_NAMES
from mctsep.envs.babyai.levels import make_level, reset_level

# The bot's longest plans on Open (3 x 3 rooms) are ~120 steps; past this it is lost.
BOT_STEP_LIMIT = 1000


def bot_plan(gym_id: str, seed: int, limit: int = BOT_STEP_LIMIT) -> list[str] | None:
    """The bot's actions from the start of (level, seed) until the mission succeeds, as text;
    None when the bot gives up, fails the mission or runs past ``limit`` steps."""
    from minigrid.utils.baby_ai_bot import BabyAIBot

    env = make_level(gym_id)
    reset_level(env, seed)
    return _play(env, BabyAIBot(env), limit)


def _play(env: Any, bot: Any, limit: int) -> list[str] | None:
    plan: list[str] = []
    for _ in range(limit):
        try:
            action = int(bot.replan())
        except Exception:  # the bot's own errors (DisappearedBoxError, an assert): no plan
            return None
        if action >= len(ACTION_NAMES):  # 'done' before the mission succeeded
            return None
        plan.append(ACTION_NAMES[action])
        _obs, reward, terminated, _truncated, _info = env.step(action)
        if terminated:
            return plan if reward > 0 else None
    return None
