"""``mctsep run`` (Algorithm 1 over a run directory) and ``mctsep demo`` (the README's main job)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.progress import task_progress
from mctsep.config import (
    ConfigError,
    EnvConfig,
    LoopConfig,
    PolicyConfig,
    RunConfig,
    load_yaml,
    search_preset,
    train_preset,
)
from mctsep.layout import RunLayout

console = Console()


def run(
    out: Path | None = typer.Option(None, "--out", help="New run folder."),
    resume: Path | None = typer.Option(None, "--resume", help="Continue this run folder."),
    config: Path | None = typer.Option(None, "--config", help="RunConfig YAML."),
    env: str | None = typer.Option(None, "--env", help="alfworld or generated."),
    model: str | None = typer.Option(None, help="HF model folder (default: SmolLM2-135M)."),
    iterations: int | None = typer.Option(None, help="T, the MCTS-EP iterations."),
    search: str = typer.Option("paper", "--search-preset", help="Search budget: paper / tiny."),
    train: str = typer.Option("cpu", "--train-preset", help="Training: paper / cpu / tiny."),
    search_tasks: int | None = typer.Option(None, help="Tasks searched per iteration."),
    expert_tasks: int | None = typer.Option(None, help="Expert walkthroughs for phase 1."),
    eval_split: str | None = typer.Option(None, help="Split evaluated after each stage."),
    eval_limit: int | None = typer.Option(None, help="Evaluate N tasks of it."),
    workers: int | None = typer.Option(None, min=1, help="Ray workers for search (1: no Ray)."),
    ray_address: str | None = typer.Option(
        None, help="An existing Ray cluster ('auto' or host:port); default: a local Ray."
    ),
    task_timeout: float | None = typer.Option(
        None, help="Seconds before a worker's search is stopped and retried once."
    ),
    gpus_per_worker: float | None = typer.Option(None, help="GPUs per search worker."),
    threads_per_worker: int | None = typer.Option(
        None, min=1, help="Torch threads per search worker (default: the cores split evenly)."
    ),
) -> None:
    """Run MCTS-EP: expert SFT, then T x (search -> SFT on B -> DPO on P), evaluating each.

    The parallel options also apply with --resume: where the searches run does not change
    what they find, so a run started on a laptop can be continued on a cluster."""
    scale = {"workers": workers, "ray_address": ray_address, "task_timeout": task_timeout,
             "gpus_per_worker": gpus_per_worker, "threads_per_worker": threads_per_worker}
    if resume is not None:
        from mctsep.loop import load_config

        cfg, root = load_config(resume), resume
        _apply(cfg, {f"parallel.{k}": v for k, v in scale.items()})
    else:
        if out is None:
            raise ConfigError("give --out DIR for a new run, or --resume DIR to continue one")
        if RunLayout(out).config.exists():
            raise ConfigError(f"{out} already holds a run: continue it with --resume {out}")
        cfg = load_yaml(config, RunConfig) if config else RunConfig(
            search=search_preset(search), train=train_preset(train)
        )
        _apply(cfg, {
            "env.name": env, "policy.model": model, "loop.iterations": iterations,
            "loop.search_tasks": search_tasks, "loop.expert_tasks": expert_tasks,
            "loop.eval_split": eval_split, "loop.eval_limit": eval_limit,
            **{f"parallel.{k}": v for k, v in scale.items()},
        })
        root = out
    execute(cfg, root)


def _apply(cfg: RunConfig, overrides: dict[str, object]) -> None:
    for key, value in overrides.items():
        if value is not None:
            section, name = key.split(".")
            setattr(getattr(cfg, section), name, value)


def execute(cfg: RunConfig, root: Path) -> None:
    from mctsep.loop import Pipeline

    start = time.perf_counter()
    with task_progress(console) as bars:
        pipeline = Pipeline(cfg, root, say=lambda m: bars.console.print(m, highlight=False),
                            bars=bars)
        pipeline.run()
    console.print(stage_table(root))
    try:
        from mctsep.report import build_report

        console.print(f"report: {build_report(root)}", highlight=False)
    except ImportError:
        pass
    console.print(f"run finished in {time.perf_counter() - start:.0f} s -> {root}",
                  highlight=False)


def stage_table(root: Path) -> Table:
    """Success rate and steps of every evaluated stage, side by side, from the run's files."""
    layout = RunLayout(root)
    stages = [("base model", layout.eval_base)]
    for i in layout.iterations():
        label = "after expert SFT" if i == 0 else f"after MCTS-EP iteration {i}"
        stages.append((label, layout.eval(i)))
    table = Table(title=f"measured on this machine ({root})")
    for col in ("stage", "tasks", "success", "95% CI", "steps (all)", "steps (won)",
                "|B|", "|P|", "held-out pref. acc."):
        table.add_column(col, justify="left" if col == "stage" else "right")
    for i, (label, folder) in enumerate(stages):
        path = folder / "eval.json"
        if not path.exists():
            continue
        o = json.loads(path.read_text())["overall"]
        b = p = acc = "-"
        it = i - 1  # stages[0] is the base model; stages[1] is iter_0
        summary = layout.search(it) / "summary.json" if it >= 1 else None
        if summary is not None and summary.exists():
            rows = json.loads(summary.read_text())
            b = str(sum(r["trajectories"] for r in rows))
            p = str(sum(r["pairs"] for r in rows))
        pref = layout.iteration(it) / "preference.json" if it >= 1 else None
        if pref is not None and pref.exists():
            data = json.loads(pref.read_text())
            if data.get("before") and data.get("after"):
                acc = f"{data['before']['accuracy']:.2f} -> {data['after']['accuracy']:.2f}"
        won = o["steps_successes"]
        table.add_row(
            label, str(o["tasks"]), f"{o['success_rate']:.2f}",
            f"{o['success_ci95'][0]:.2f}-{o['success_ci95'][1]:.2f}", f"{o['steps_all']:.1f}",
            "-" if won is None else f"{won:.1f}", b, p, acc,
        )
    return table


def demo_config(env: str) -> RunConfig:
    """Sized to finish within 15 minutes on a 2-core CPU with SmolLM2-135M: 6 evaluation tasks
    (one per type) capped at 15 steps, 64 expert walkthroughs (one {"messages"} row each, as
    configs/alfworld_cpu.yaml trains), MCTS with the paper's width and simulations on 2 tasks
    (lookahead 5, 8 moves, flattened priors), one epoch per training stage. Inference in
    bfloat16 (2.4x faster on an AMX CPU: benchmarks/policy_speed.py)."""
    split_eval = "valid_seen" if env == "alfworld" else "test"
    return RunConfig(
        env=EnvConfig(name=env, max_steps=15),
        policy=PolicyConfig(list_candidates=False, dtype="bfloat16"),
        search=search_preset("paper", max_steps=8, max_depth=5, prior_temperature=10.0),
        # one epoch of batches of 4 rows: 16 optimizer steps on the expert rows
        train=train_preset("cpu", max_steps=None, grad_accum=4, learning_rate=4e-4,
                           max_length=2048),
        loop=LoopConfig(
            iterations=1, expert_split="train", expert_tasks=64, search_split="train",
            search_tasks=2, eval_split=split_eval, eval_limit=6, eval_sample="stratified",
        ),
    )


def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Run folder (resumes if present)."),
    env: str | None = typer.Option(
        None, help="alfworld or generated (default: alfworld when ALFWORLD_DATA is set)."
    ),
) -> None:
    """The main job on the embedded default: base model, after expert SFT, after one MCTS-EP
    iteration, as one table, plus the report."""
    env = env or ("alfworld" if os.environ.get("ALFWORLD_DATA") else "generated")
    layout = RunLayout(out)
    cfg = load_yaml(layout.config, RunConfig) if layout.config.exists() else demo_config(env)
    console.print(f"demo: SmolLM2-135M on {cfg.env.name} tasks -> {out} "
                  f"(eval {cfg.loop.eval_limit} {cfg.loop.eval_split} tasks per stage)",
                  highlight=False)
    execute(cfg, out)
