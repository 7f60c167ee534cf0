"""Several trees searched together, all their pending questions answered in one call per round.

Each tree is an ``MCTS.steps`` generator on its own environment. A round takes the question
every running tree is waiting on, answers them together (``answer_all``: one batched call per
kind where the policy has ``prior_many`` / ``critic_many``, else one by one), sends each tree
its answer and lets it run to its next question, stepping only its own engine. When a tree
finishes, its slot starts the next task. A tree sees the same answers in the same order as when
searched alone, so it is the same tree (float32; batched forwards may round in the last digits).

Why: on a GPU one forward for K prompts costs little more than one; on a CPU the forwards are
near its matmul rate already and batching gains less (benchmarks/search_speed.py, issue #17).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

from mctsep.envs.base import Task
from mctsep.policy.base import Policy, greedy
from mctsep.search.mcts import MCTS, Ask, Steps, answer
from mctsep.search.tree import Tree


def answer_all(policy: Policy, asks: Sequence[Ask]) -> list[Any]:
    """The answers to ``asks``, in order, each kind in one call where the policy batches it.

    An "act" is answered as the argmax of a batched prior (``Policy.act``'s definition)."""
    found: list[Any] = [None] * len(asks)
    prior_many = getattr(policy, "prior_many", None)
    critic_many = getattr(policy, "critic_many", None)
    scored = [i for i, a in enumerate(asks) if a.kind in ("prior", "act")]
    if prior_many is not None and scored:
        probs = prior_many([(asks[i].state, asks[i].candidates) for i in scored])
        for i, p in zip(scored, probs, strict=True):
            found[i] = list(p) if asks[i].kind == "prior" else greedy(p, asks[i].candidates)
    judged = [i for i, a in enumerate(asks) if a.kind == "critic"]
    if critic_many is not None and judged:
        for i, v in zip(judged, critic_many([asks[i].state for i in judged]), strict=True):
            found[i] = float(v)
    for i, ask in enumerate(asks):
        if found[i] is None:
            found[i] = answer(policy, ask)
    return found


def search_lockstep(
    searches: Sequence[MCTS],
    tasks: Iterable[Task],
    policy: Policy,
    deliver: Callable[[Task, Tree], None],
) -> None:
    """Search every task of ``tasks`` on ``len(searches)`` slots at once (each slot an MCTS on
    its own environment), answering with ``policy``; ``deliver(task, tree)`` as each finishes.

    A tree's ``stats.seconds`` is the wall time from its start to its end, rounds spent on the
    other trees' questions included.
    """
    queue = iter(tasks)
    running: dict[int, tuple[Task, Steps, Ask]] = {}

    def start(slot: int) -> None:
        for task in queue:
            steps = searches[slot].steps(task)
            try:
                running[slot] = (task, steps, next(steps))
                return
            except StopIteration as finished:  # a search that asked nothing
                deliver(task, finished.value)

    for slot in range(len(searches)):
        start(slot)
    while running:
        slots = list(running)
        answers = answer_all(policy, [running[s][2] for s in slots])
        for slot, reply in zip(slots, answers, strict=True):
            task, steps, _ = running[slot]
            try:
                running[slot] = (task, steps, steps.send(reply))
            except StopIteration as finished:
                del running[slot]
                deliver(task, finished.value)
                start(slot)
