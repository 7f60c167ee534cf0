"""Evaluation episodes on Ray workers: the pool the searches use (``collect.ray_pool``), with a
play job.

An episode is a function of its task and the policy alone (one greedy attempt, the prompt cache
emptied before each task: ``evaluate.play.evaluate`` does the same in this process), so where it
is played does not change it, and a run's evaluations spread over the workers of its searches
(``parallel.workers``). On a 2-core CPU two one-thread workers play 1.09x the episodes of one
two-thread process (benchmarks/eval_workers.py); with one policy per GPU, N workers play N.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mctsep.collect.ray_pool import PoolWorker, RayPool
from mctsep.config import EnvConfig, ParallelConfig, PolicyConfig
from mctsep.core.types import Task
from mctsep.evaluate.episode import Episode, Played


@dataclass(frozen=True)
class PlaySpec:
    """A play job (picklable): the environment and policy sections of the config, the step cap
    and how actions are decoded (``play``'s ``decode``)."""

    env: EnvConfig
    policy: PolicyConfig
    max_steps: int
    decode: str = "score"
    threads: int = 1

    def worker(self) -> type[PoolWorker]:
        return PlayWorker

    def read(self, answer: tuple[dict[str, Any], str | None]) -> Played:
        data, dtype = answer
        return Played(Episode(**data), dtype)


class PlayWorker(PoolWorker):
    """One Ray actor: an environment and a policy, playing one task per call."""

    def __init__(self, spec: PlaySpec) -> None:
        super().__init__(spec.env, spec.policy, spec.threads)
        self.spec = spec

    def run(self, task: dict[str, Any]) -> tuple[dict[str, Any], str | None]:
        """The episode as JSON, and the dtype the policy resolved to on this worker."""
        from mctsep.evaluate.play import play

        episode = play(self.game, self.policy, self.task(task), self.spec.max_steps,
                       decode=self.spec.decode)
        return episode.to_json(), getattr(self.policy, "dtype", None)


def play_workers(tasks: list[Task], out: Path, env: EnvConfig, policy: PolicyConfig,
                 max_steps: int, parallel: ParallelConfig, decode: str = "score"
                 ) -> RayPool | None:
    """Workers for ``evaluate(..., workers=...)``, each building ``policy`` on ``env``, where
    ``parallel`` asks for them and more than one of ``tasks`` is left to play under ``out``
    (one episode is not worth starting Ray for); else None: play in this process."""
    from mctsep.evaluate.play import episode_path

    unplayed = sum(not episode_path(out, t).exists() for t in tasks)
    if not parallel.distributed or unplayed < 2:
        return None
    return RayPool(PlaySpec(env, policy, max_steps, decode), parallel)
