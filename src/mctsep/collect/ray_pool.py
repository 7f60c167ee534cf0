"""Work spread over Ray actors, on this machine or an existing Ray cluster: searches, and
evaluation episodes (``evaluate.workers``).

Both are embarrassingly parallel across tasks, so each actor owns what one task needs: an
environment and a policy (on the CPU with ``threads`` torch threads, or one GPU per actor). What
an actor is and how its answer is read back is the job's (``Job``: ``WorkerSpec`` for search);
the pool only hands out tasks and collects answers as they finish, for the caller to write
(``collect.collect`` writes a search's folder). Faults: a worker that dies or runs past
``task_timeout`` is replaced and its task retried once, then given up with the reason.

Ray is imported only here, and only when a collection asks for more than one worker (or a
cluster address): ``--workers 1`` stays in this process without Ray.
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any, Protocol

from mctsep.collect.base import TaskFailure
from mctsep.config import EnvConfig, ParallelConfig, PolicyConfig, SearchConfig
from mctsep.core.errors import ParallelError
from mctsep.envs.base import Task
from mctsep.policy.base import fresh_cache
from mctsep.search.tree import Tree

# A task is retried once after its worker died or timed out; then it is given up.
MAX_ATTEMPTS = 2
# How often the driver wakes while no search finishes (seconds); with a task timeout it also
# wakes at the nearest deadline, so a task is stopped on time even if it would finish soon after.
POLL_SECONDS = 0.5

# Called once per finished task: the task, the job's decoded answer, and the attempts it took.
Answer = Callable[[Task, Any, int], None]


class Job(Protocol):
    """What a pool's actors do (a frozen dataclass, picklable: it travels to every worker).

    ``worker()`` is the actor class (a ``PoolWorker``), built with the job itself and answering
    ``run(task)``; ``read`` turns that answer back into what the driver delivers."""

    threads: int

    def worker(self) -> type[PoolWorker]: ...

    def read(self, answer: Any) -> Any: ...


class PoolWorker:
    """An actor's environment and policy, built from the driver's own config sections (so a
    worker is built exactly as the driver would build it), and its process id for the fault
    handling and progress displays (``RayPool.on_start``). Subclasses answer ``run(task)``."""

    def __init__(self, env: EnvConfig, policy: PolicyConfig, threads: int) -> None:
        import torch

        from mctsep.envs.registry import make_env
        from mctsep.policy.factory import make_policy

        torch.set_num_threads(threads)
        self.data_path = env.data_path
        self.policy = make_policy(policy)
        self.game = make_env(env.name, max_steps=env.max_steps, mode=env.mode)

    def pid(self) -> int:
        return os.getpid()

    def task(self, task: dict[str, Any]) -> Task:
        """``task`` as this worker's files hold it, with the prompt cache emptied: an answer
        does not depend on which tasks the same worker ran before."""
        from mctsep.envs.registry import resolve_task

        fresh_cache(self.policy)
        return resolve_task(task, self.data_path)


@dataclass(frozen=True)
class WorkerSpec:
    """A search job (picklable): the environment, policy and search sections of the config."""

    env: EnvConfig
    policy: PolicyConfig
    search: SearchConfig
    threads: int = 1

    def worker(self) -> type[PoolWorker]:
        return SearchWorker

    def read(self, answer: tuple[dict[str, Any], dict[str, Any]]) -> Tree:
        data, images = answer
        tree = Tree.from_json(data)
        tree.images = images
        return tree


class SearchWorker(PoolWorker):
    """One Ray actor: an environment, a policy and an MCTS, searching one task per call."""

    def __init__(self, spec: WorkerSpec) -> None:
        from mctsep.search.mcts import MCTS

        super().__init__(spec.env, spec.policy, spec.threads)
        self.mcts = MCTS(self.game, self.policy, spec.search)

    def run(self, task: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
        """The tree as JSON and the pixels of the frames it names (a visual environment's;
        the driver writes them with the tree)."""
        tree = self.mcts.search(self.task(task))
        return tree.to_json(), tree.images


def init_ray(address: str | None = None) -> None:
    """Connect to the cluster at ``address``, or start a local Ray (no dashboard, quiet)."""
    import ray

    # Ray starts workers at nice 15, for background work. Here the workers are the job: at nice
    # 15 next to any busy process they starve (an actor took 140 s to load a tiny model beside
    # two busy processes on 2 cores, against 6 s at nice 0). Set it before Ray starts.
    os.environ.setdefault("RAY_worker_niceness", "0")
    args: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                            "logging_level": "ERROR"}
    if address:
        args["address"] = address
    ray.init(**args)


@dataclass
class _Worker:
    actor: Any
    pid: int


class RayPool:
    """``job`` over ``cfg.workers`` Ray actors: a ``collect.Searcher`` for a search job (its
    answers are trees), an evaluation's player for a play job.

    ``on_start(task, pid)`` is called when a task is handed to the worker process ``pid``
    (progress displays; the fault test uses it to kill that process mid-task).
    """

    def __init__(
        self,
        spec: Job,
        cfg: ParallelConfig,
        on_start: Callable[[Task, int], None] | None = None,
    ) -> None:
        self.spec = spec
        self.cfg = cfg
        self.on_start = on_start
        self.startup_seconds = 0.0  # Ray start and first policy loads, of the last run()

    def run(self, tasks: list[Task], deliver: Answer) -> list[TaskFailure]:
        try:
            import ray
        except ImportError as exc:
            raise ParallelError(
                "--workers > 1 needs Ray: pip install 'mctsep[ray]' (or use --workers 1)"
            ) from exc
        if not self.cfg.ray_address:
            # Same file system as the workers: a bad model path fails here, in one line,
            # rather than as a worker that dies while starting.
            from mctsep.policy.backends.hf.loading import resolve_model_path

            resolve_model_path(self.spec.policy.model)

        begin = time.perf_counter()
        started_ray = not ray.is_initialized()
        if started_ray:
            init_ray(self.cfg.ray_address)
        workers: list[_Worker] = []
        try:
            return self._run(ray, tasks, deliver, workers, begin)
        finally:
            for w in workers:
                ray.kill(w.actor, no_restart=True)
            if started_ray:
                ray.shutdown()

    def _threads(self, ray: Any) -> int:
        if self.cfg.threads_per_worker:
            return self.cfg.threads_per_worker
        cpus = int(ray.cluster_resources().get("CPU", os.cpu_count() or 1))
        return max(1, cpus // self.cfg.workers)

    def _wait(self, running: dict[Any, tuple[_Worker, Task, float]]) -> float:
        """Seconds to wait for a result: until the next poll, or the nearest task deadline."""
        if self.cfg.task_timeout is None or not running:
            return POLL_SECONDS
        nearest = min(start for _, _, start in running.values()) + self.cfg.task_timeout
        return max(0.0, min(POLL_SECONDS, nearest - time.monotonic()))

    def _run(self, ray: Any, tasks: list[Task], deliver: Answer, workers: list[_Worker],
             begin: float) -> list[TaskFailure]:
        from ray.exceptions import GetTimeoutError, RayActorError, RayTaskError

        threads = self._threads(ray)
        spec = replace(self.spec, threads=threads)
        remote = ray.remote(spec.worker()).options(
            num_cpus=threads, num_gpus=self.cfg.gpus_per_worker, max_restarts=0
        )

        def spawn(n: int = 1) -> list[_Worker]:
            actors = [remote.remote(spec) for _ in range(n)]  # they start side by side
            try:
                pids = ray.get([a.pid.remote() for a in actors])
            except RayActorError as exc:
                raise ParallelError(f"a worker failed to start: {_first_line(exc)}") from exc
            started = [_Worker(a, pid) for a, pid in zip(actors, pids, strict=True)]
            workers.extend(started)
            return started

        def retire(worker: _Worker) -> None:
            workers.remove(worker)
            ray.kill(worker.actor, no_restart=True)

        queue = deque(tasks)
        attempts: dict[str, int] = {}
        failures: list[TaskFailure] = []
        idle = spawn(min(self.cfg.workers, len(tasks)))
        self.startup_seconds = time.perf_counter() - begin
        running: dict[Any, tuple[_Worker, Task, float]] = {}

        def give_back(task: Task, reason: str) -> None:
            if attempts[task.id] < MAX_ATTEMPTS:
                queue.appendleft(task)
            else:
                failures.append(TaskFailure(task.id, reason, attempts[task.id]))

        while queue or running:
            while idle and queue:
                worker, task = idle.pop(), queue.popleft()
                attempts[task.id] = attempts.get(task.id, 0) + 1
                running[worker.actor.run.remote(asdict(task))] = (worker, task,
                                                                  time.monotonic())
                if self.on_start:
                    self.on_start(task, worker.pid)
            done, _ = ray.wait(list(running), num_returns=1, timeout=self._wait(running))
            for ref in done:
                worker, task, _ = running.pop(ref)
                try:
                    answer = self.spec.read(ray.get(ref))
                except RayActorError as exc:
                    retire(worker)
                    idle.extend(spawn())
                    give_back(task, f"worker process died ({type(exc).__name__})")
                    continue
                except (RayTaskError, GetTimeoutError) as exc:
                    idle.append(worker)  # the task raised; the worker itself is fine
                    give_back(task, f"raised: {_first_line(exc)}")
                    continue
                idle.append(worker)
                deliver(task, answer, attempts[task.id])
            if self.cfg.task_timeout is not None:
                now = time.monotonic()
                for ref, (worker, task, start) in list(running.items()):
                    if now - start > self.cfg.task_timeout:
                        del running[ref]
                        retire(worker)
                        idle.extend(spawn())
                        give_back(task, f"timed out after {self.cfg.task_timeout:g} s")
        return failures


def _first_line(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None) or exc
    text = str(cause).strip().splitlines()
    return text[-1] if text else type(cause).__name__
