"""Playing generated games' expert plans on the real TextWorld engine.

A generated game is only as good as the engine's verdict on it, so this plays the walkthrough
exactly as ALFWorld would (PddlEnv + AlfredDemangler, no mctsep adapter in between) and says
where it breaks. Games are independent, so a batch can be split over processes: the cost is
the engine's PDDL translation on every load, not Python.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from mctsep.envs.alfworld.generated import game_data, goal_for_seed


@dataclass(frozen=True, slots=True)
class GameCheck:
    seed: int
    reason: str  # "" when the plan is admissible at every step and wins at the last one only
    load_s: float
    reset_s: float
    step_s: float  # mean seconds per step
    steps: int

    @property
    def ok(self) -> bool:
        return self.reason == ""


def _engine() -> Any:
    import textworld
    from alfworld.agents.environment.alfred_tw_env import AlfredDemangler, AlfredInfos
    from textworld.envs.pddl import PddlEnv

    infos = textworld.EnvInfos(won=True, admissible_commands=True, extras=["walkthrough"])
    return AlfredInfos(AlfredDemangler(PddlEnv(infos), shuffle=False))


def _play(env: Any, seed: int) -> GameCheck:
    game = game_data(seed)
    t0 = time.perf_counter()
    env.load(game)
    t1 = time.perf_counter()
    state = env.reset()
    t2 = time.perf_counter()
    shown = f"Your task is to: {goal_for_seed(seed)}." in state.feedback
    reason = "" if shown else "goal not in the first observation"
    plan = game["walkthrough"]
    for i, command in enumerate(plan, 1):
        if reason:
            break
        if command not in state["admissible_commands"]:
            reason = f"step {i}: {command!r} not admissible"
            break
        state, _, _ = env.step(command)
        if bool(state["won"]) != (i == len(plan)):
            reason = f"step {i}: won={state['won']} ({command!r}, plan of {len(plan)})"
    t3 = time.perf_counter()
    return GameCheck(seed, reason, t1 - t0, t2 - t1, (t3 - t2) / max(len(plan), 1), len(plan))


def _check_chunk(seeds: list[int]) -> list[GameCheck]:
    env = _engine()
    return [_play(env, seed) for seed in seeds]


def check_games(seeds: list[int] | range, workers: int = 1) -> list[GameCheck]:
    """Play every seed's walkthrough on a fresh engine per worker; results in seed order.

    Workers are spawned, not forked: a parent that already runs torch threads must not fork.
    """
    seeds = list(seeds)
    if workers <= 1 or len(seeds) < 2:
        return _check_chunk(seeds)
    chunks = [seeds[i::workers] for i in range(workers)]
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        results = [check for part in pool.map(_check_chunk, chunks) for check in part]
    order = {seed: i for i, seed in enumerate(seeds)}
    return sorted(results, key=lambda c: order[c.seed])
