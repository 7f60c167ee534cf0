"""``mctsep search`` and ``mctsep verify``: collect B and P from MCTS trees, and check B."""

from __future__ import annotations

from pathlib import Path
from typing import get_args

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.options import CONFIG, MODE, SET, build_config
from mctsep.cli.progress import task_progress
from mctsep.cli.tables import print_table
from mctsep.config import ConfigError
from mctsep.core.sampling import TaskSample, draw
from mctsep.core.types import Task

console = Console()


def search(
    out: Path = typer.Option(..., "--out", help="Output folder (resumes if it exists)."),
    config: Path | None = CONFIG,
    preset: str | None = typer.Option(None, help="Search budget preset: paper (default) or tiny."),
    sets: list[str] = SET,
    env: str | None = typer.Option(
        None, "--env", help="A registered environment (default: alfworld)."
    ),
    mode: str | None = MODE,
    split: str | None = typer.Option(
        None, help="Split to take tasks from (default: the env's train split)."
    ),
    tasks: int | None = typer.Option(
        None, "--tasks", min=1, help="N tasks of the split (default: all)."
    ),
    sample: str = typer.Option(
        "first", help="Which N: 'first' in the split's order, 'stratified' over task types, or "
        "'uniform' (a seeded sample in the split's proportions)."
    ),
    task_ids: list[str] = typer.Option(
        [], "--task", help="Search only this task of the split, by id as trees name it "
        "(webshop:synthetic/2968); repeatable. Re-searching a run's own trees under another "
        "setting compares tree by tree."
    ),
    model: str | None = typer.Option(None, help="HF model folder (default: SmolLM2-135M)."),
    adapter: str | None = typer.Option(None, help="LoRA adapter folder."),
    data: str | None = typer.Option(
        None, help="The environment's data folder (ALFWorld: default $ALFWORLD_DATA)."
    ),
    dtype: str | None = typer.Option(None, help="Policy dtype: auto, float32, bfloat16, float16."),
    seed: int | None = typer.Option(
        None, help="Seed for sampled expansion and --sample stratified / uniform."
    ),
    workers: int | None = typer.Option(
        None, min=1, help="Ray workers searching at once (1: no Ray)."
    ),
    batch_tasks: int | None = typer.Option(
        None, min=1, help="Trees searched in lockstep, their model calls batched (this process)."
    ),
    force: bool = typer.Option(False, "--force", help="Empty --out first and start over."),
) -> None:
    """Run MCTS on tasks and write trees, B (sft.jsonl) and P (dpo.jsonl).

    Every search constant is a config field: --set search.simulations=5, --set
    search.use_critic=false, --set parallel.task_timeout=600, ...

    --out remembers the settings that made it: a second search with other settings is refused
    (pass another --out, or --force); more tasks or more workers extend it."""
    from mctsep.collect import collect, make_searcher, read_failures
    from mctsep.core.folder import ensure_writable
    from mctsep.envs import registry
    from mctsep.provenance import claim, search_settings

    choices = ("first", *get_args(TaskSample))
    if sample not in choices:
        *others, last = (repr(c) for c in choices)
        raise ConfigError(f"--sample {sample!r}: choose {', '.join(others)} or {last}")
    cfg = build_config(config, preset, sets, env=env, flags={
        "env.data_path": data, "env.mode": mode, "policy.model": model,
        "policy.adapter": adapter, "policy.dtype": dtype, "search.seed": seed,
        "parallel.workers": workers, "parallel.batch_tasks": batch_tasks,
    })
    name = cfg.env.name
    split = split or registry.get(name).train_split
    pool = registry.task_source(name, cfg.env.data_path).tasks(split)
    if task_ids:
        chosen = pick(pool, task_ids, split)
    else:
        chosen = pool[:tasks] if sample == "first" else draw(pool, tasks, cfg.search.seed, sample)
    if not chosen:
        raise ConfigError(f"no tasks selected from split '{split}' (--tasks {tasks})")
    ensure_writable(out)
    # A searched episode is capped by its moves: the engine stops at search.max_moves too.
    engine_cfg = cfg.env.model_copy(update={"max_steps": cfg.search.max_moves})

    def build_policy(policy_cfg):
        from mctsep.policy.factory import make_policy

        with console.status("loading the policy"):
            return make_policy(policy_cfg)

    settings = search_settings(cfg, engine_cfg.max_steps)
    with claim(out, "search", settings, force=force):
        searcher = make_searcher(engine_cfg, cfg.policy, cfg.search, cfg.parallel, build_policy)
        where = f" on {cfg.parallel.workers} workers" if cfg.parallel.distributed else ""
        with task_progress(console) as bar:
            budget = preset or (str(config) if config else "paper")
            job = bar.add_task(f"MCTS ({budget}) on {split}{where}", total=len(chosen))
            yields = collect(searcher, chosen, cfg.search, cfg.policy, out,
                             on_task=lambda _y: bar.advance(job))
    print_summary(yields)
    print_failures(read_failures(out))
    console.print(f"trees, trajectories.jsonl, sft.jsonl, dpo.jsonl -> {out}", highlight=False)


def pick(pool: list[Task], task_ids: list[str], split: str) -> list[Task]:
    """The tasks of ``pool`` named by ``task_ids``, in the order given, each once."""
    by_id = {t.id: t for t in pool}
    unknown = [i for i in task_ids if i not in by_id]
    if unknown:
        shape = f"ids look like {pool[0].id}; " if pool else ""
        raise ConfigError(f"--task {unknown[0]}: no such task in split '{split}' ({shape}a "
                          "tree's 'task' field names its task)")
    return [by_id[i] for i in dict.fromkeys(task_ids)]


def print_summary(yields) -> None:
    per_task = Table(title="per task")
    for col in ("task", "type", "won", "|B|", "|P|", "env steps", "policy calls", "s"):
        per_task.add_column(col, justify="left" if col in ("task", "type") else "right")
    for y in yields:
        per_task.add_row(
            y.task.split("/")[-3] if y.task.count("/") >= 3 else y.task, y.task_type,
            "yes" if y.won else "no", str(y.trajectories), str(y.pairs), str(y.env_steps),
            str(y.policy_calls),
            f"{y.seconds:.0f}" + (" (resumed)" if y.resumed else "")
            + (f" ({y.attempts} attempts)" if y.attempts > 1 else ""),
        )
    print_table(console, per_task)
    n = len(yields)
    if n == 0:
        console.print("no task finished its search", highlight=False)
        return
    secs = sum(y.seconds for y in yields)
    total = Table(title="search summary")
    for col in ("tasks", "success found", "|B|", "|P|", "|B| / task", "|P| / task",
                "env steps", "policy calls", "s / task"):
        total.add_column(col, justify="right")
    b, p = sum(y.trajectories for y in yields), sum(y.pairs for y in yields)
    total.add_row(
        str(n), str(sum(y.success_found for y in yields)), str(b), str(p),
        f"{b / n:.1f}", f"{p / n:.1f}", str(sum(y.env_steps for y in yields)),
        str(sum(y.policy_calls for y in yields)), f"{secs / n:.1f}",
    )
    print_table(console, total)


def print_failures(failures) -> None:
    for f in failures:
        console.print(f"[red]given up[/] {f.task} after {f.attempts} attempts: {f.reason} "
                      "(search the folder again to retry it)", highlight=False)


def verify(
    folder: Path = typer.Argument(..., help="A `mctsep search` output folder."),
) -> None:
    """Replay every B trajectory in a fresh environment; report how many reach won."""
    from mctsep.core.files import DataError, read_jsonl
    from mctsep.envs.base import Env
    from mctsep.envs.registry import engine_of, resolve_task

    path = folder / "trajectories.jsonl"
    if not path.exists():
        raise ConfigError(f"{path} not found: pass a folder written by `mctsep search`")
    rows = read_jsonl(path, "pass the trajectories.jsonl `mctsep search` wrote")
    for number, row in enumerate(rows, start=1):
        if not isinstance(row.get("task"), dict) or not isinstance(row.get("actions"), list):
            raise DataError(f"{path}: row {number} has no task and actions list: pass the "
                            "trajectories.jsonl `mctsep search` wrote")
    engines: dict[str, Env] = {}
    won = 0
    failures = []
    with task_progress(console) as bar:
        job = bar.add_task("replaying B", total=len(rows))
        for row in rows:
            try:
                task = resolve_task(row["task"])
            except TypeError as exc:
                raise DataError(f"{path}: a row's task is not a task mctsep wrote ({exc})") from exc
            if task.env not in engines:  # no step cap: a trajectory is replayed whole
                engines[task.env] = engine_of(task).engine(10_000)  # wins are the same in
                # every mode: the default one replays
            env = engines[task.env]
            env.reset(task)
            steps = [env.step(a) for a in row["actions"]]
            if steps and steps[-1].won:
                won += 1
            else:
                failures.append(f"{task.id}: {row['actions']}")
            bar.advance(job)
    console.print(f"{won} / {len(rows)} trajectories reach won", highlight=False)
    for line in failures:
        console.print(f"[red]not won[/] {line}", highlight=False)
    if failures:
        raise typer.Exit(1)
