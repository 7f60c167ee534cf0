"""``mctsep search`` and ``mctsep verify``: collect B and P from MCTS trees, and check B."""

from __future__ import annotations

import json
from pathlib import Path
from typing import get_args

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.progress import task_progress
from mctsep.config import ConfigError, ParallelConfig, PolicyConfig, search_preset
from mctsep.envs.registry import ENV_NAMES, make_env, task_source
from mctsep.sampling import stratified

console = Console()


def search(
    out: Path = typer.Option(..., "--out", help="Output folder (resumes if it exists)."),
    env: str = typer.Option("alfworld", "--env", help=f"One of {', '.join(ENV_NAMES)}."),
    split: str = typer.Option("train", help="Split to take tasks from."),
    tasks: int | None = typer.Option(None, "--tasks", help="N tasks of the split (default: all)."),
    sample: str = typer.Option(
        "first", help="Which N: 'first' in the split's order, or 'stratified' over task types."
    ),
    preset: str = typer.Option("paper", help="Search budget preset: paper or tiny."),
    model: str | None = typer.Option(None, help="HF model folder (default: SmolLM2-135M)."),
    adapter: str | None = typer.Option(None, help="LoRA adapter folder."),
    data: str | None = typer.Option(None, help="ALFWorld data folder (default: $ALFWORLD_DATA)."),
    simulations: int | None = typer.Option(None, help="Override: simulations per move."),
    max_depth: int | None = typer.Option(None, help="Override: lookahead depth d_max."),
    width: int | None = typer.Option(None, help="Override: children per expansion."),
    max_steps: int | None = typer.Option(None, help="Override: moves per episode."),
    critic_threshold: float | None = typer.Option(None, help="Override: tau."),
    c_puct: float | None = typer.Option(None, help="Override: PUCT's exploration constant."),
    prior_temperature: float | None = typer.Option(
        None, help="Override: children's priors pi^(1/T) (1: the paper)."
    ),
    dtype: str = typer.Option("auto", help="Policy dtype: auto, float32, bfloat16, float16."),
    no_critic: bool = typer.Option(False, "--no-critic", help="Expand every leaf."),
    seed: int = typer.Option(0, help="Seed for sampled expansion."),
    workers: int = typer.Option(1, min=1, help="Ray workers searching at once (1: no Ray)."),
    ray_address: str | None = typer.Option(
        None, help="An existing Ray cluster ('auto' or host:port); default: a local Ray."
    ),
    task_timeout: float | None = typer.Option(
        None, help="Seconds before a worker's task is stopped and retried once."
    ),
    gpus_per_worker: float = typer.Option(0.0, help="GPUs per worker (1: one policy per GPU)."),
    threads_per_worker: int | None = typer.Option(
        None, min=1, help="Torch threads per worker (default: the cores split evenly)."
    ),
) -> None:
    """Run MCTS on tasks and write trees, B (sft.jsonl) and P (dpo.jsonl)."""
    from mctsep.collect import collect_with, make_searcher, read_failures
    from mctsep.policy.hf import HFPolicy

    overrides = {
        k: v
        for k, v in {
            "simulations": simulations, "max_depth": max_depth, "width": width,
            "max_steps": max_steps, "critic_threshold": critic_threshold, "c_puct": c_puct,
            "prior_temperature": prior_temperature,
        }.items()
        if v is not None
    }
    if no_critic:
        overrides["use_critic"] = False
    cfg = search_preset(preset, seed=seed, **overrides)
    dtypes = get_args(PolicyConfig.model_fields["dtype"].annotation)  # the config's own list
    if dtype not in dtypes:
        raise ConfigError(f"--dtype {dtype!r}: choose {', '.join(dtypes[:-1])} or {dtypes[-1]}")
    if sample not in ("first", "stratified"):
        raise ConfigError(f"--sample {sample!r}: choose 'first' or 'stratified'")
    pool = task_source(env, data).tasks(split)
    chosen = pool[:tasks] if sample == "first" else stratified(pool, tasks, seed)
    if not chosen:
        raise ConfigError(f"no tasks selected from split '{split}' (--tasks {tasks})")
    policy_cfg = PolicyConfig(model=model, adapter=adapter, dtype=dtype)
    parallel = ParallelConfig(workers=workers, ray_address=ray_address,
                              task_timeout=task_timeout, gpus_per_worker=gpus_per_worker,
                              threads_per_worker=threads_per_worker)

    def local():
        with console.status("loading the policy"):
            return make_env(env, max_steps=cfg.max_steps), HFPolicy.from_config(policy_cfg)

    searcher = make_searcher(parallel, env, cfg.max_steps, policy_cfg, cfg, local, data)
    where = f" on {workers} workers" if parallel.distributed else ""
    with task_progress(console) as bar:
        job = bar.add_task(f"MCTS ({preset}) on {split}{where}", total=len(chosen))
        yields = collect_with(searcher, chosen, cfg, policy_cfg, out,
                              on_task=lambda _y: bar.advance(job))
    print_summary(yields)
    print_failures(read_failures(out))
    console.print(f"trees, trajectories.jsonl, sft.jsonl, dpo.jsonl -> {out}", highlight=False)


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
    console.print(per_task)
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
    console.print(total)


def print_failures(failures) -> None:
    for f in failures:
        console.print(f"[red]given up[/] {f.task} after {f.attempts} attempts: {f.reason} "
                      "(search the folder again to retry it)", highlight=False)


def verify(
    folder: Path = typer.Argument(..., help="A `mctsep search` output folder."),
) -> None:
    """Replay every B trajectory in a fresh environment; report how many reach won."""
    from mctsep.collect import resolve_task
    from mctsep.envs.alfworld import AlfworldEnv

    path = folder / "trajectories.jsonl"
    if not path.exists():
        raise ConfigError(f"{path} not found: pass a folder written by `mctsep search`")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    env = AlfworldEnv(max_steps=10_000)
    won = 0
    failures = []
    with task_progress(console) as bar:
        job = bar.add_task("replaying B", total=len(rows))
        for row in rows:
            task = resolve_task(row["task"])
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
