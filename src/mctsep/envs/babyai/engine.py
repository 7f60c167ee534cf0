"""BabyAI behind mctsep's Env protocol: text actions, two observation modes, exact snapshots.

One episode is one (level, seed) task (``tasks.py``) on minigrid's own level code; the engine
adds only what the protocol needs:

* Actions are BALROG's six words (``actions.ACTION_NAMES``); ``actions()`` lists those that
  would change the state (``actions.effective``), or all six with ``all_actions=True`` (BALROG
  offers all six always). Any action counts a step. One of the six that does nothing here goes
  to minigrid, which does nothing; any other text changes nothing too (minigrid's ``done``,
  a pure no-op, is stepped in its place, so minigrid's step count stays the engine's).
* Observations, ``mode="text"``: BabyAI-Text's description of the egocentric 7 x 7 view
  (``describe.py``); ``mode="visual"``: a short text (what the agent carries) and the RGB frame
  of the same view in ``Step.image`` and ``observation().image``. The frame is minigrid's
  ``get_pov_render``, the agent's point of view as BALROG's VLM mode renders it, not the full
  grid: both modes then see exactly the same cells, so text and visual results differ by how
  the view is given, not by what can be seen (the full map would make exploration trivial).
  ``tile_size`` 32 gives 224 x 224 pixels (BALROG: 16, 112 x 112, small for a VLM's patches).
  The first observation (``reset``) starts with the mission: "Your task is to: <mission>".
* Reward is the paper's outcome reward r_o: ``won`` when minigrid's verifier says the mission
  succeeded (``progress`` = ``reward`` = 1.0), else 0. There is no 0.5 class: every level here
  has a one-clause mission (go to / pick up / put next to / open), so no goal condition can
  hold alone; the bot's subgoals (go next to X, pick X up, ...) are steps of its own plan, not
  conditions of the mission, and paying for them would pay for the bot's route over others.
  A mission the verifier fails (a strict level's wrong object) ends the episode with 0.
* The episode ends when the mission succeeds or fails, or after ``max_steps`` actions; minigrid
  itself never truncates (``levels.UNCAPPED``).
* ``snapshot()`` deep-copies the unwrapped minigrid env (grid, agent, carried object, the
  verifier's own memory such as what was carried a step ago, the seeded generator); ``restore``
  deep-copies it back, so a snapshot can be restored any number of times. Without that payload
  (a snapshot from elsewhere) it replays the action prefix from the reset.
* ``expert()`` is minigrid's BabyAI bot from the task's start (``expert.py``).

Everything is deterministic given (task, action prefix): minigrid draws a layout only from the
reset seed, and its step uses no randomness.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

from mctsep.core.errors import EnvError
from mctsep.core.types import PROGRESS_DONE, PROGRESS_NONE, Observation, Snapshot, Step, Task
from mctsep.envs.babyai.actions import ACTION_INDEX, ACTION_NAMES, NO_OP, effective
from mctsep.envs.babyai.describe import carrying_line, describe
from mctsep.envs.babyai.expert import bot_plan
from mctsep.envs.babyai.levels import make_level, reset_level
from mctsep.envs.babyai.tasks import parse_task_id

MODES = ("text", "visual")
DEFAULT_MAX_STEPS = 64  # the horizon BabyAI gives its one-room levels (room_size ** 2)
DEFAULT_TILE_SIZE = 32
VIEW_LINE = "The image is your view: you stand at its bottom centre, facing up"


@dataclass(frozen=True, slots=True)
class _Fast:
    """A snapshot's exact state: a private copy of the minigrid env and the engine's counters."""

    gym_id: str
    env: Any
    image: Any  # the view's encoding (gen_obs()["image"]); never written to
    steps: int
    done: bool
    won: bool


class BabyAIEnv:
    """BabyAI levels from minigrid (``envs.base.Env``); see the module docstring.

    ``mode``: ``"text"`` or ``"visual"``; ``tile_size``: pixels per grid cell of the visual
    frame; ``all_actions``: list all six actions in every state instead of those that do
    something.
    """

    def __init__(self, max_steps: int = DEFAULT_MAX_STEPS, mode: str = "text",
                 tile_size: int = DEFAULT_TILE_SIZE, all_actions: bool = False) -> None:
        if mode not in MODES:
            raise EnvError(f"unknown BabyAI observation mode '{mode}': choose one of "
                           f"{', '.join(MODES)}")
        if max_steps < 1:
            raise EnvError(f"max_steps must be at least 1, got {max_steps}")
        if tile_size < 1:
            raise EnvError(f"tile_size must be at least 1, got {tile_size}")
        self.max_steps = max_steps
        self.mode = mode
        self.tile_size = tile_size
        self.all_actions = all_actions
        self._task: Task | None = None
        self._gym_id = ""
        self._seed = 0
        self._env: Any = None
        self._image: Any = None
        self._frame: Any = None
        self._actions: list[str] = []
        self._steps = 0
        self._done = False
        self._won = False

    # -- protocol --------------------------------------------------------------------------

    def reset(self, task: Task) -> str:
        level, seed = parse_task_id(task.id)
        if self._env is None or self._gym_id != level.gym_id:
            self._env = make_level(level.gym_id)
        obs = reset_level(self._env, seed)
        mission = str(self._env.mission)
        if mission != task.goal:
            raise EnvError(f"BabyAI task {task.id} was written for another minigrid: its goal "
                           f"'{task.goal}' is '{mission}' under minigrid here; list the tasks "
                           "again with BabyAITasks")
        self._task, self._gym_id, self._seed = task, level.gym_id, seed
        self._set_view(obs["image"])
        self._actions, self._steps, self._done, self._won = [], 0, False, False
        return f"Your task is to: {mission}\n\n{self._text()}"

    def step(self, action: str) -> Step:
        if self._task is None:
            raise RuntimeError("step() before reset(): call reset(task) first")
        if self._done:
            raise RuntimeError("step() after the episode ended: call reset(task) or restore()")
        obs, reward, terminated, _truncated, _info = self._env.step(
            ACTION_INDEX.get(action, NO_OP))
        self._set_view(obs["image"])
        self._actions.append(action)
        self._steps += 1
        self._won = bool(terminated and reward > 0)
        self._done = bool(terminated) or self._steps >= self.max_steps
        progress = PROGRESS_DONE if self._won else PROGRESS_NONE
        image = self.frame() if self.mode == "visual" else None
        return Step(self._text(), progress, self._done, self._won, progress, image=image)

    def actions(self) -> list[str]:
        """The actions that change the state, in ``ACTION_NAMES`` order (all six with
        ``all_actions``); none once the episode is over."""
        if self._task is None:
            raise RuntimeError("actions() before reset(): call reset(task) first")
        if self._done:
            return []
        return list(ACTION_NAMES) if self.all_actions else effective(self._env)

    def snapshot(self) -> Snapshot:
        if self._task is None:
            raise RuntimeError("snapshot() before reset(): call reset(task) first")
        fast = _Fast(self._gym_id, copy.deepcopy(self._env), self._image, self._steps,
                     self._done, self._won)
        return Snapshot(self._task, tuple(self._actions), fast)

    def restore(self, snapshot: Snapshot) -> None:
        fast = snapshot.payload
        if not isinstance(fast, _Fast):
            self.replay(snapshot.task, snapshot.actions)
            return
        level, seed = parse_task_id(snapshot.task.id)
        if level.gym_id != fast.gym_id:
            raise EnvError(f"snapshot of {fast.gym_id} restored as task {snapshot.task.id}")
        self._task, self._gym_id, self._seed = snapshot.task, fast.gym_id, seed
        self._env = copy.deepcopy(fast.env)
        self._image, self._frame = fast.image, None
        self._actions = list(snapshot.actions)
        self._steps, self._done, self._won = fast.steps, fast.done, fast.won

    def expert(self) -> list[str] | None:
        """minigrid's BabyAI bot from the task's start, as text actions (possibly longer than
        ``max_steps`` on the multi-room level: callers count such plans as not won)."""
        if self._task is None:
            return None
        return bot_plan(self._gym_id, self._seed)

    # -- extras ----------------------------------------------------------------------------

    def replay(self, task: Task, actions: tuple[str, ...] | list[str]) -> None:
        """The slow, always-correct path: reset and re-issue every action."""
        self.reset(task)
        for action in actions:
            self.step(action)

    def observation(self) -> Observation:
        """The current observation: its text and, in visual mode, the frame."""
        if self._task is None:
            raise RuntimeError("observation() before reset(): call reset(task) first")
        return Observation(self._text(), self.frame() if self.mode == "visual" else None)

    def frame(self) -> Any:
        """The agent's view as an RGB frame (7 * tile_size square, uint8), in either mode."""
        if self._task is None:
            raise RuntimeError("frame() before reset(): call reset(task) first")
        if self._frame is None:
            self._frame = self._env.get_pov_render(self.tile_size)
        return self._frame

    def description(self) -> list[str]:
        """BabyAI-Text's lines for the current view (the text mode's observation)."""
        return describe(self._image)

    @property
    def task(self) -> Task | None:
        return self._task

    @property
    def minigrid(self) -> Any:
        """The unwrapped minigrid env being played (read it; stepping it bypasses the engine)."""
        return self._env

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def done(self) -> bool:
        return self._done

    @property
    def won(self) -> bool:
        return self._won

    # -- internals -------------------------------------------------------------------------

    def _set_view(self, image: Any) -> None:
        self._image, self._frame = image, None

    def _text(self) -> str:
        if self.mode == "text":
            return "\n".join(describe(self._image))
        carried = carrying_line(self._image)
        return VIEW_LINE if carried is None else f"{VIEW_LINE}\n{carried}"


__all__ = ["DEFAULT_MAX_STEPS", "DEFAULT_TILE_SIZE", "MODES", "VIEW_LINE", "BabyAIEnv"]
