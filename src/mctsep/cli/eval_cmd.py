"""``mctsep eval``: one attempt per task, the paper's table, resumable."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.markdown import Markdown

from mctsep.atomic import atomic_open
from mctsep.cli.progress import task_progress
from mctsep.config import ConfigError, PolicyConfig
from mctsep.envs.registry import ENV_NAMES, make_env, task_source

console = Console()


def evaluate(
    out: Path = typer.Option(..., "--out", help="Results folder (an interrupted run resumes)."),
    model: str | None = typer.Option(None, help="HF model folder (default: SmolLM2-135M)."),
    adapter: str | None = typer.Option(None, help="LoRA adapter folder."),
    env: str = typer.Option("alfworld", "--env", help=f"One of {', '.join(ENV_NAMES)}."),
    split: str = typer.Option("valid_seen", help="Split to evaluate on."),
    limit: int | None = typer.Option(None, help="The first N tasks of the split, in order."),
    max_steps: int = typer.Option(50, help="Step cap per episode."),
    decode: str = typer.Option("score", help="score (candidate scoring) or generate (free text)."),
    data: str | None = typer.Option(None, help="ALFWorld data folder (default: $ALFWORLD_DATA)."),
) -> None:
    """Evaluate a policy: success rate and steps per task type, as in the paper."""
    from mctsep.eval import comparison_table
    from mctsep.eval import evaluate as run_eval
    from mctsep.policy.hf import HFPolicy

    if decode not in ("score", "generate"):
        raise ConfigError(f"--decode must be 'score' or 'generate', not '{decode}'")
    tasks = task_source(env, data).tasks(split)[:limit]
    if not tasks:
        raise ConfigError(f"no tasks selected from split '{split}' (--limit {limit})")
    with console.status("loading the policy"):
        policy = HFPolicy.from_config(PolicyConfig(model=model, adapter=adapter))
    game = make_env(env, max_steps=max_steps)
    meta = {"model": model or "SmolLM2-135M-Instruct", "adapter": adapter, "env": env,
            "split": split, "decode": decode}
    wins = 0
    with task_progress(console) as bar:
        job = bar.add_task(f"eval on {split}", total=len(tasks))

        def tick(episode, resumed: bool) -> None:
            nonlocal wins
            wins += int(episode.won)
            bar.update(job, advance=1, description=f"eval on {split} ({wins} won)")

        report = run_eval(tasks, game, policy, out, max_steps, decode, tick, meta)
    console.print(Markdown((out / "eval.md").read_text()))
    with atomic_open(out / "comparison.md") as fh:
        fh.write(comparison_table(report, "mctsep (this run)"))
    console.print(f"episodes, eval.json, eval.md, comparison.md (next to the paper's rows) -> "
                  f"{out}", highlight=False)
