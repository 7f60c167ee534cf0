"""``mctsep envs``: look at the task sources, play a game by hand, replay the expert plans."""

from __future__ import annotations

from collections import Counter

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.options import MODE
from mctsep.cli.progress import task_progress
from mctsep.cli.tables import print_table
from mctsep.envs import registry
from mctsep.envs.base import EnvError, Task
from mctsep.envs.registry import make_env, task_source

app = typer.Typer(help="Environments: list, play, check expert plans.", no_args_is_help=True)
console = Console()

EnvOpt = typer.Option("alfworld", "--env", help="A registered environment (mctsep envs names).")
DataOpt = typer.Option(None, "--data", help="The environment's data folder (default "
                       "$ALFWORLD_DATA / $WEBSHOP_DATA).")


def _select(tasks: list[Task], limit: int | None) -> list[Task]:
    return tasks if limit is None else tasks[:limit]


@app.command("names")
def names() -> None:
    """The registered environments, their default splits and report columns."""
    table = Table(title="environments")
    for col in ("name", "train split", "eval split", "task types (report columns)"):
        table.add_column(col)
    for name in registry.names():
        spec = registry.get(name)
        table.add_row(name, spec.train_split, spec.eval_split, ", ".join(spec.task_types))
    print_table(console, table)


@app.command("list")
def list_tasks(env: str = EnvOpt, data: str | None = DataOpt) -> None:
    """Splits and task counts per task type."""
    source = task_source(env, data)
    table = Table(title=f"{env} tasks")
    table.add_column("split")
    columns = registry.get(env).task_types
    for name in columns:
        table.add_column(name, justify="right")
    table.add_column("total", justify="right", style="bold")
    for split in source.splits():
        counts = Counter(t.task_type for t in source.tasks(split))
        table.add_row(split, *(str(counts[n]) for n in columns), str(sum(counts.values())))
    print_table(console, table)


@app.command("expert")
def expert(
    split: str | None = typer.Option(None, help="Split to replay (default: the env's "
                                     "evaluation split)."),
    env: str = EnvOpt,
    data: str | None = DataOpt,
    limit: int | None = typer.Option(None, help="Only the first N tasks of the split."),
) -> None:
    """Replay every expert plan on the real engine; print solved / total per task type."""
    from mctsep.envs.expert_replay import replay_expert

    spec = registry.get(env)
    split = split or spec.eval_split
    tasks = _select(task_source(env, data).tasks(split), limit)
    game = make_env(env, max_steps=10_000)
    solved: Counter[str] = Counter()
    total: Counter[str] = Counter()
    reward: Counter[str] = Counter()
    failures: list[str] = []
    with task_progress(console) as bar:
        job = bar.add_task(f"expert plans on {split}", total=len(tasks))
        for task in tasks:
            result = replay_expert(game, task)
            total[task.task_type] += 1
            reward[task.task_type] += result.final
            if result.won and not result.reason:
                solved[task.task_type] += 1
            else:
                failures.append(f"{task.id}: {result.reason}")
            bar.advance(job)
    table = Table(title=f"expert plans, {env} {split}")
    table.add_column("task type")
    table.add_column("solved / total", justify="right")
    scored = spec.metric == "reward"
    if scored:
        table.add_column("mean reward x 100", justify="right")

    def cells(won: float, n: float, got: float) -> list[str]:
        return [f"{won:g} / {n:g}", *([f"{100 * got / n:.1f}"] if scored else [])]

    for name in spec.task_types:
        if total[name]:
            table.add_row(name, *cells(solved[name], total[name], reward[name]))
    table.add_row("all", *cells(sum(solved.values()), sum(total.values()), sum(reward.values())),
                  style="bold")
    print_table(console, table)
    _exit_on(failures, "failed")


def _exit_on(problems: list[str], label: str) -> None:
    """Print each problem a check found after its table, and exit 1 when there was any."""
    for line in problems:
        console.print(f"[red]{label}[/] {line}", highlight=False)
    if problems:
        raise typer.Exit(1)


@app.command("check")
def check(
    split: list[str] = typer.Option([], help="Splits to check (repeatable; default: all)."),
    env: str = EnvOpt,
    data: str | None = DataOpt,
) -> None:
    """Check that every task starts at progress 0: the partial reward r_o must be earned.

    Reads each game's first state without playing it (ALFWorld: the PDDL problem's :init);
    exits 1 when some task starts above 0."""
    spec = registry.get(env)
    if spec.start_progress is None:
        raise EnvError(f"environment '{env}' cannot tell a task's first progress without "
                       "playing it: nothing to check")
    source = task_source(env, data)
    splits = split or source.splits()
    table = Table(title=f"progress at the first state, {env}")
    for col in ("split", "tasks", "start above 0"):
        table.add_column(col, justify="left" if col == "split" else "right")
    above: list[str] = []
    with task_progress(console) as bar:
        for name in splits:
            tasks = source.tasks(name)
            job = bar.add_task(f"checking {name}", total=len(tasks))
            found = 0
            for task in tasks:
                progress = spec.start_progress(task)
                if progress > 0:
                    found += 1
                    above.append(f"{task.id}: {progress}")
                bar.advance(job)
            table.add_row(name, str(len(tasks)), str(found))
    print_table(console, table)
    _exit_on(above, "starts above 0")


@app.command("play")
def play(
    split: str | None = typer.Option(None, help="Split to take the task from (default: the "
                                     "env's evaluation split)."),
    task: str = typer.Option("0", help="Task index in the split, or a substring of its id."),
    env: str = EnvOpt,
    data: str | None = DataOpt,
    max_steps: int = typer.Option(50, help="Episode length cap."),
    mode: str | None = MODE,
) -> None:
    """Play a task by hand. Type a command; 'actions' lists admissible ones, 'undo', 'quit'.
    In a visual mode only the observations' text is printed (the frames are for a model)."""
    tasks = task_source(env, data).tasks(split or registry.get(env).eval_split)
    chosen = _pick(tasks, task)
    game = make_env(env, max_steps=max_steps, mode=mode)
    console.print(f"[bold]{chosen.task_type}[/] {chosen.id}", highlight=False)
    console.print(game.reset(chosen), highlight=False)
    history = [game.snapshot()]
    while True:
        try:
            line = input("> ").strip()
        except EOFError:
            break
        if line in ("quit", "exit"):
            break
        if line == "actions":
            console.print("\n".join(game.actions()), highlight=False)
            continue
        if line == "undo":
            if len(history) > 1:
                history.pop()
            game.restore(history[-1])
            console.print(f"(back to step {len(history) - 1})")
            continue
        step = game.step(line)
        history.append(game.snapshot())
        console.print(step.observation, highlight=False)
        if step.done:
            verdict = "[green]won[/]" if step.won else "[red]episode over[/]"
            console.print(f"{verdict} after {len(history) - 1} steps (progress {step.progress})")
            break


def _pick(tasks: list[Task], key: str) -> Task:
    if key.isdigit():
        index = int(key)
        if index >= len(tasks):
            raise EnvError(f"task index {index} out of range: the split has {len(tasks)} tasks")
        return tasks[index]
    matches = [t for t in tasks if key in t.id]
    if not matches:
        raise EnvError(f"no task id contains '{key}': run `mctsep envs list` to see the splits")
    return matches[0]

