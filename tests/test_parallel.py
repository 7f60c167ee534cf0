"""Search on Ray workers: the same trees and rows as in-process search, a worker killed mid-task,
and tasks that time out (given up with the reason, searched again on resume).

Real parts throughout: a local Ray, the ALFWorld engine on generated games, a tiny HF model."""

from __future__ import annotations

import json
import os
import shutil
import signal
import threading
from pathlib import Path

import pytest

from mctsep.collect import InProcessSearcher, collect, read_failures, tree_name
from mctsep.collect.ray_pool import RayPool, WorkerSpec, init_ray
from mctsep.config import EnvConfig, ParallelConfig, PolicyConfig, search_preset
from mctsep.envs.alfworld import AlfworldEnv
from mctsep.envs.alfworld.generated import GeneratedTasks
from mctsep.envs.base import Task
from mctsep.policy.backends.hf.policy import HFPolicy

pytestmark = pytest.mark.slow

# Without the critic gate and with a high c_puct, the tiny random model's trees on these games
# hold partial rewards, so their P is not empty (checked below).
SEARCH = search_preset("tiny", max_moves=8, max_depth=4, simulations=4, width=3, c_puct=5.0,
                       use_critic=False)


@pytest.fixture(scope="module")
def tasks() -> list[Task]:
    train = GeneratedTasks().tasks("train")
    return [train[i] for i in (1, 3, 10, 0)]


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One local Ray for the module (RayPool leaves a Ray it did not start running)."""
    import ray

    init_ray()
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def policy_cfg(base_model: Path) -> PolicyConfig:
    # the mean score: under the sum the tiny random model prefers the shortest commands and
    # these trees hold no pair to compare (scoring is not what these tests are about)
    return PolicyConfig(model=str(base_model), action_score="mean")


@pytest.fixture(scope="module")
def sequential(tasks, policy_cfg, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sequential")
    policy = HFPolicy.from_config(policy_cfg)
    searcher = InProcessSearcher(AlfworldEnv(max_steps=SEARCH.max_moves), policy, SEARCH)
    collect(searcher, tasks, SEARCH, policy_cfg, out)
    return out


def pool(policy_cfg: PolicyConfig, **parallel) -> RayPool:
    spec = WorkerSpec(EnvConfig(name="generated", max_steps=SEARCH.max_moves), policy_cfg, SEARCH)
    return RayPool(spec, ParallelConfig(threads_per_worker=1, **parallel))


def trees(out: Path) -> dict[str, dict]:
    found = {}
    for path in sorted((out / "trees").iterdir()):
        data = json.loads(path.read_text())
        data["stats"].pop("seconds")
        data["task"].pop("source")  # the worker's path to the same game
        found[path.name] = data
    return found


def rows(out: Path, name: str) -> list[str]:
    return sorted((out / name).read_text().splitlines())


def test_two_workers_write_what_one_process_writes(tasks, policy_cfg, sequential, tmp_path):
    yields = collect(pool(policy_cfg, workers=2), tasks, SEARCH, policy_cfg, tmp_path)
    assert [y.task for y in yields] == [t.id for t in tasks]  # task order, not finish order
    assert trees(tmp_path) == trees(sequential)
    searched = trees(sequential).values()
    assert sum(len(t["nodes"]) for t in searched) > 4 * len(tasks)  # real trees, not roots
    for name in ("sft.jsonl", "dpo.jsonl", "trajectories.jsonl"):
        assert rows(tmp_path, name) == rows(sequential, name)
    assert rows(sequential, "dpo.jsonl")  # the comparison covers preference rows
    assert not (tmp_path / "failures.json").exists()


def test_a_worker_killed_mid_task_is_replaced_and_its_task_retried(
    tasks, policy_cfg, sequential, tmp_path
):
    killed: list[int] = []

    def kill_first(task: Task, pid: int) -> None:
        if not killed:
            killed.append(pid)
            # 0.1 s in: the worker is loading the game or searching (a task takes ~1 s)
            threading.Timer(0.1, os.kill, (pid, signal.SIGKILL)).start()

    searcher = pool(policy_cfg, workers=2)
    searcher.on_start = kill_first
    yields = collect(searcher, tasks, SEARCH, policy_cfg, tmp_path)
    assert killed
    assert len(yields) == len(tasks) and max(y.attempts for y in yields) == 2
    for name in ("sft.jsonl", "dpo.jsonl"):
        assert rows(tmp_path, name) == rows(sequential, name)  # every row, each once
    assert trees(tmp_path) == trees(sequential)


def test_timed_out_tasks_are_given_up_with_the_reason_then_resumed(
    tasks, policy_cfg, sequential, tmp_path
):
    task = tasks[0]
    slow = pool(policy_cfg, workers=2, task_timeout=0.05)
    assert collect(slow, [task], SEARCH, policy_cfg, tmp_path) == []
    (failure,) = read_failures(tmp_path)
    assert (failure.task, failure.attempts) == (task.id, 2)
    assert failure.reason == "timed out after 0.05 s"
    assert not list((tmp_path / "trees").iterdir())
    assert (tmp_path / "sft.jsonl").read_text() == ""

    (y,) = collect(pool(policy_cfg, workers=2), [task], SEARCH, policy_cfg, tmp_path)
    assert y.task == task.id and not y.resumed
    assert not (tmp_path / "failures.json").exists()
    name = tree_name(task)
    assert trees(tmp_path)[name] == trees(sequential)[name]


def test_search_command_with_two_workers(base_model: Path, tmp_path: Path, capsys) -> None:
    from mctsep.cli.app import main

    args = ["search", "--env", "generated", "--split", "train", "--tasks", "2", "--preset",
            "tiny", "--model", str(base_model), "--workers", "2", "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "on 2 workers" in out and "search summary" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [row["task"] for row in summary] == ["generated/train/0", "generated/train/1"]


def test_a_worker_that_cannot_start_is_one_clear_error(policy_cfg, tasks, tmp_path) -> None:
    from mctsep.collect.ray_pool import ParallelError

    broken = policy_cfg.model_copy(update={"adapter": str(tmp_path / "no-such-adapter")})
    with pytest.raises(ParallelError, match="failed to start: .*no-such-adapter"):
        collect(pool(broken, workers=2), tasks[:1], SEARCH, broken, tmp_path / "out")
    assert not (tmp_path / "out" / "summary.json").exists()


def test_run_searches_on_workers_with_the_stage_adapter(base_model: Path, tmp_path: Path) -> None:
    """`mctsep run --workers 2`: the search stage gives the workers the previous stage's adapter
    and writes what the in-process stage writes."""
    from mctsep.config import EnvConfig, LoopConfig, RunConfig
    from mctsep.core.layout import RunLayout
    from mctsep.pipeline import Pipeline
    from tests.train.conftest import tiny_config

    cfg = RunConfig(
        env=EnvConfig(name="generated", max_steps=SEARCH.max_moves),
        policy=PolicyConfig(model=str(base_model)), search=SEARCH,
        train=tiny_config(max_steps=2),
        loop=LoopConfig(expert_tasks=4, search_tasks=2, eval_split="test"),
    )
    one, many = tmp_path / "one", tmp_path / "many"
    Pipeline(cfg, one).expert_sft()
    RunLayout(many).iteration(0).mkdir(parents=True)
    shutil.copytree(RunLayout(one).adapter(0), RunLayout(many).adapter(0))
    Pipeline(cfg, one).search(1)
    said: list[str] = []
    spread = cfg.model_copy(update={"parallel": ParallelConfig(workers=2, threads_per_worker=1)})
    Pipeline(spread, many, say=said.append).search(1)
    assert any("MCTS on 2" in m for m in said)
    a, b = RunLayout(one).search(1), RunLayout(many).search(1)
    assert trees(a) == trees(b) and len(trees(a)) == 2
    assert rows(a, "dpo.jsonl") == rows(b, "dpo.jsonl")


def test_search_command_reports_tasks_given_up(base_model: Path, tmp_path: Path, capsys) -> None:
    from mctsep.cli.app import main

    args = ["search", "--env", "generated", "--split", "train", "--tasks", "1", "--preset",
            "tiny", "--model", str(base_model), "--workers", "2",
            "--set", "parallel.task_timeout=0.05", "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "no task finished its search" in out
    assert "given up generated/train/0 after 2 attempts: timed out after 0.05 s" in out


# -- evaluation episodes on the same workers (evaluate.workers) ---------------------------------


def episodes(out: Path) -> dict[str, dict]:
    return {p.name: json.loads(p.read_text()) for p in sorted((out / "episodes").iterdir())}


def test_two_workers_play_the_episodes_one_process_plays(tasks, policy_cfg, tmp_path) -> None:
    """Same episodes, files and report on two workers as in this process, and a resumed
    evaluation plays only what is missing (the episode already written stays as it was)."""
    from mctsep.evaluate import evaluate
    from mctsep.evaluate.workers import play_workers

    env_cfg = EnvConfig(name="generated", max_steps=6)
    here = evaluate(tasks, AlfworldEnv(max_steps=6), HFPolicy.from_config(policy_cfg),
                    tmp_path / "here", max_steps=6)
    out = tmp_path / "workers"
    out.joinpath("episodes").mkdir(parents=True)
    first = next(iter(episodes(tmp_path / "here")))
    shutil.copy(tmp_path / "here" / "episodes" / first, out / "episodes" / first)
    parallel = ParallelConfig(workers=2, threads_per_worker=1)
    workers = play_workers(tasks, out, env_cfg, policy_cfg, 6, parallel)
    assert workers is not None
    seen: list[tuple[str, bool]] = []
    there = evaluate(tasks, None, None, out, max_steps=6, workers=workers,
                     on_episode=lambda e, resumed: seen.append((e.task, resumed)))
    assert episodes(out) == episodes(tmp_path / "here")
    assert sum(len(e["actions"]) for e in episodes(out).values()) > len(tasks)  # real play
    assert there == here and there["meta"]["dtype"] == "float32"
    assert sorted(seen) == sorted((t.id, t.id == seen[0][0]) for t in tasks)  # 1 resumed
    # nothing left to play, or one worker: no Ray
    assert play_workers(tasks, out, env_cfg, policy_cfg, 6, parallel) is None
    assert play_workers(tasks, tmp_path / "x", env_cfg, policy_cfg, 6, ParallelConfig()) is None


def test_episodes_a_worker_could_not_play_fail_the_evaluation_by_name(
    tasks, policy_cfg, tmp_path
) -> None:
    from mctsep.collect.ray_pool import ParallelError
    from mctsep.evaluate import evaluate
    from mctsep.evaluate.workers import play_workers

    slow = play_workers(tasks[:2], tmp_path, EnvConfig(name="generated", max_steps=6), policy_cfg,
                        6, ParallelConfig(workers=2, threads_per_worker=1, task_timeout=0.05))
    with pytest.raises(ParallelError, match=r"[12] of 2 episodes could not be played .*"
                                            r"timed out after 0.05 s.*plays the missing ones"
                       ) as failed:
        evaluate(tasks[:2], None, None, tmp_path, max_steps=6, workers=slow)
    assert not (tmp_path / "eval.json").exists()
    # a task can finish within 0.05 s on its worker: what was played is kept for the resume
    missing = int(str(failed.value).split(" of ")[0])
    played = list((tmp_path / "episodes").glob("*.json")) if missing < 2 else []
    assert len(played) == 2 - missing


def test_run_evaluates_on_the_workers(base_model: Path, tmp_path: Path, monkeypatch) -> None:
    """With parallel.workers 2 a run's evaluation is played by the pool (a play job holding
    the stage's adapter), and its report is the in-process run's."""
    from mctsep.collect.ray_pool import RayPool
    from mctsep.config import LoopConfig, RunConfig
    from mctsep.core.layout import RunLayout
    from mctsep.evaluate.workers import PlaySpec
    from mctsep.pipeline import Pipeline

    cfg = RunConfig(env=EnvConfig(name="generated", max_steps=5),
                    policy=PolicyConfig(model=str(base_model)),
                    loop=LoopConfig(eval_split="test", eval_limit=3))
    jobs: list[object] = []
    run = RayPool.run

    def spy(self, tasks, deliver):
        jobs.append(self.spec)
        return run(self, tasks, deliver)

    monkeypatch.setattr(RayPool, "run", spy)
    one = Pipeline(cfg, tmp_path / "one").evaluate(None, RunLayout(tmp_path / "one").eval(0),
                                                   "base")
    assert not jobs
    spread = cfg.model_copy(update={"parallel": ParallelConfig(workers=2, threads_per_worker=1)})
    many = Pipeline(spread, tmp_path / "many").evaluate(
        None, RunLayout(tmp_path / "many").eval(0), "base")
    assert [type(j) for j in jobs] == [PlaySpec]
    assert many["overall"] == one["overall"] and many["overall"]["tasks"] == 3
    assert episodes(RunLayout(tmp_path / "many").eval(0)) == episodes(
        RunLayout(tmp_path / "one").eval(0))


def test_eval_command_with_two_workers(base_model: Path, tmp_path: Path, capsys) -> None:
    from mctsep.cli.app import main

    args = ["eval", "--env", "generated", "--split", "test", "--limit", "2", "--max-steps", "3",
            "--model", str(base_model), "--workers", "2", "--out", str(tmp_path)]
    assert main(args) == 0
    report = json.loads((tmp_path / "eval.json").read_text())
    assert report["overall"]["tasks"] == 2 and report["meta"]["dtype"] == "float32"
    assert len(list((tmp_path / "episodes").iterdir())) == 2
    assert "episodes, eval.json" in capsys.readouterr().out
