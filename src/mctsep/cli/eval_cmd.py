"""``mctsep eval``: one attempt per task, the paper's table, resumable."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.markdown import Markdown

from mctsep.cli.options import CONFIG, MODE, SET, build_config
from mctsep.cli.progress import task_progress
from mctsep.config import DEFAULT_MODEL, ConfigError
from mctsep.core.atomic import atomic_open

if TYPE_CHECKING:
    from mctsep.config import RunConfig
    from mctsep.core.types import Task
    from mctsep.envs.registry import EnvSpec

console = Console()


def evaluate(
    out: Path = typer.Option(..., "--out", help="Results folder (an interrupted run resumes)."),
    config: Path | None = CONFIG,
    sets: list[str] = SET,
    model: str | None = typer.Option(None, help="HF model folder (default: SmolLM2-135M)."),
    adapter: str | None = typer.Option(None, help="LoRA adapter folder."),
    env: str | None = typer.Option(
        None, "--env", help="A registered environment (default: alfworld)."
    ),
    mode: str | None = MODE,
    split: str | None = typer.Option(None, help="Split to evaluate on (default: the env's)."),
    limit: int | None = typer.Option(
        None, min=1, help="The first N tasks of the split, in order."
    ),
    max_steps: int | None = typer.Option(
        None, min=1, help="Step cap per episode (default: 50)."
    ),
    decode: str = typer.Option("score", help="score (candidate scoring) or generate (free text)."),
    data: str | None = typer.Option(
        None, help="The environment's data folder (ALFWorld: default $ALFWORLD_DATA)."
    ),
    workers: int | None = typer.Option(
        None, min=1, help="Ray workers playing episodes side by side (1: this process; default: "
        "the config's parallel.workers)."),
    force: bool = typer.Option(False, "--force", help="Empty --out first and start over."),
) -> None:
    """Evaluate a policy: success rate and steps per task type, as in the paper.

    --out remembers the model, adapter and settings that made it: evaluating another policy
    into it is refused (pass another --out, or --force)."""
    from mctsep.core.folder import ensure_writable
    from mctsep.envs import registry
    from mctsep.provenance import claim, eval_settings

    if decode not in ("score", "generate"):
        raise ConfigError(f"--decode must be 'score' or 'generate', not '{decode}'")
    cfg = build_config(config, None, sets, env=env, flags={
        "env.data_path": data, "env.max_steps": max_steps, "env.mode": mode,
        "policy.model": model,
        "policy.adapter": adapter, "parallel.workers": workers,
    })
    spec = registry.get(cfg.env.name)
    split = split or spec.eval_split
    tasks = spec.tasks(cfg.env.data_path).tasks(split)[:limit]
    if not tasks:
        raise ConfigError(f"no tasks selected from split '{split}' (--limit {limit})")
    ensure_writable(out)
    with claim(out, "eval", eval_settings(cfg, split, decode), force=force):
        _play(cfg, spec, tasks, split, decode, out)


def _play(
    cfg: RunConfig, spec: EnvSpec, tasks: list[Task], split: str, decode: str, out: Path
) -> None:
    """Load the policy, play every task not yet played, write the tables."""
    from mctsep.evaluate import comparison_table
    from mctsep.evaluate import evaluate as run_eval
    from mctsep.evaluate.workers import play_workers
    from mctsep.policy.factory import make_policy

    game, policy = None, None
    workers = play_workers(tasks, out, cfg.env, cfg.policy, cfg.env.max_steps, cfg.parallel,
                           decode)
    if workers is None:
        with console.status("loading the policy"):
            policy = make_policy(cfg.policy)
        game = spec.engine(cfg.env.max_steps, cfg.env.mode)
    meta = {"model": cfg.policy.model or DEFAULT_MODEL, "adapter": cfg.policy.adapter,
            "env": cfg.env.name, "mode": spec.mode(cfg.env.mode), "split": split,
            "decode": decode, "metric": spec.metric}
    wins = 0
    with task_progress(console) as bar:
        job = bar.add_task(f"eval on {split}", total=len(tasks))

        def tick(episode, resumed: bool) -> None:
            nonlocal wins
            wins += int(episode.won)
            bar.update(job, advance=1, description=f"eval on {split} ({wins} won)")

        report = run_eval(tasks, game, policy, out, cfg.env.max_steps, decode, tick, meta,
                          columns=spec.task_types, workers=workers)
    console.print(Markdown((out / "eval.md").read_text()))
    with atomic_open(out / "comparison.md") as fh:
        fh.write(comparison_table(report, "mctsep (this run)", spec.published,
                                  spec.published_split))
    console.print(f"episodes, eval.json, eval.md, comparison.md (next to published rows) -> "
                  f"{out}", highlight=False)
