"""A tiny deterministic world and a scripted policy, for unit tests of the search logic only.

World (the goal: open the door):

    start --go a--> hall --take key--> holding key (0.5) --open door--> won (1)
      |               '--go back--> start
      '--go b--> pit (terminal, lost)
    "look" anywhere: "Nothing happens." and no change.
"""

from __future__ import annotations

from collections.abc import Sequence

from mctsep.core.state import State
from mctsep.envs.base import EnvError, Snapshot, Step, Task
from mctsep.envs.registry import EnvSpec, register

TASK = Task(id="fake/door", goal="open the door", task_type="Pick&Place", source="fake",
            env="fake")

GRAPH: dict[str, dict[str, str]] = {
    "start": {"go a": "hall", "go b": "pit", "look": "start"},
    "hall": {"take key": "key", "go back": "start", "look": "hall"},
    "key": {"open door": "won", "look": "key"},
    "pit": {},
    "won": {},
}
PROGRESS = {"start": 0.0, "hall": 0.0, "key": 0.5, "pit": 0.0, "won": 1.0}
TERMINAL = {"pit", "won"}


class FakeEnv:
    def __init__(self, max_steps: int = 50) -> None:
        self.max_steps = max_steps
        self.node = "start"
        self.prefix: list[str] = []
        self.steps = 0
        self.resets = 0
        self.task = TASK

    def reset(self, task: Task) -> str:
        self.task, self.node, self.prefix, self.steps = task, "start", [], 0
        self.resets += 1
        return "You are at the start. Your task is to: open the door."

    def step(self, action: str) -> Step:
        self.steps += 1
        self.prefix.append(action)
        nxt = GRAPH[self.node].get(action)
        if nxt is None or nxt == self.node:
            obs = "Nothing happens."
        else:
            self.node = nxt
            obs = f"You are in {nxt}."
        won = self.node == "won"
        done = self.node in TERMINAL or self.steps >= self.max_steps
        return Step(obs, float(won), done, won, PROGRESS[self.node])

    def actions(self) -> list[str]:
        return sorted(GRAPH[self.node])

    def idle_actions(self) -> list[str]:
        """``envs.base.IdleActions``: "look" goes nowhere."""
        return [a for a in self.actions() if GRAPH[self.node][a] == self.node]

    def snapshot(self) -> Snapshot:
        return Snapshot(self.task, tuple(self.prefix), (self.node, self.steps))

    def restore(self, snapshot: Snapshot) -> None:
        self.node, self.steps = snapshot.payload
        self.prefix = list(snapshot.actions)
        self.task = snapshot.task

    def expert(self) -> list[str] | None:
        return ["go a", "take key", "open door"]


class FakePolicy:
    """Priors from fixed weights; the critic's answer from the last observation."""

    def __init__(
        self, weights: dict[str, float] | None = None, critic_value: float = 0.9
    ) -> None:
        self.weights = weights or {}
        self.critic_value = critic_value
        self.calls = {"prior": 0, "act": 0, "critic": 0}
        self.critic_states: list[State] = []

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        self.calls["prior"] += 1
        raw = [self.weights.get(c, 1.0) for c in candidates]
        total = sum(raw)
        return [r / total for r in raw]

    def act(self, state: State, candidates: Sequence[str]) -> str:
        self.calls["act"] += 1
        probs = self.prior(state, candidates)
        self.calls["prior"] -= 1
        return candidates[max(range(len(candidates)), key=lambda i: probs[i])]

    def critic(self, state: State) -> float:
        self.calls["critic"] += 1
        self.critic_states.append(state)
        return self.critic_value


class PlanGuide:
    """Scripted policy with most prior mass on the next action of a known plan: a stand-in for
    a trained policy, so short searches on real games surely find wins (what is under test is
    the search or the stages around it, on the real engine). ``plans`` is one plan for every
    state, or a plan per first observation (one per task)."""

    def __init__(self, plans: list[str] | dict[str, list[str]]) -> None:
        self.plans = plans

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        plan = self.plans if isinstance(self.plans, list) else self.plans.get(state.observation, [])
        want = plan[state.depth] if state.depth < len(plan) else None
        raw = [3.0 if c == want else 1.0 for c in candidates]
        return [r / sum(raw) for r in raw]

    def act(self, state: State, candidates: Sequence[str]) -> str:
        probs = self.prior(state, candidates)
        return candidates[max(range(len(candidates)), key=lambda i: probs[i])]

    def critic(self, state: State) -> float:
        return 1.0


class FakeTasks:
    """The door world as a task source: the same world under a few task ids per split."""

    def splits(self) -> list[str]:
        return ["train", "test"]

    def tasks(self, split: str) -> list[Task]:
        if split not in self.splits():
            raise EnvError(f"no fake split {split!r}")
        types = ("Pick&Place", "Heat&Place")
        return [Task(f"fake/{split}/door-{i}", TASK.goal, types[i % 2], "fake", "fake")
                for i in range(6 if split == "train" else 3)]


# The fake world registers itself like any environment package does: one call, nothing else.
register(EnvSpec(name="fake", tasks=lambda _data: FakeTasks(),
                 make=lambda max_steps: FakeEnv(max_steps=max_steps),
                 task_types=("Pick&Place", "Heat&Place"), eval_split="test"))
