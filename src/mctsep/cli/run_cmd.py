"""``mctsep run`` (Algorithm 1 over a run directory) and ``mctsep demo`` (the README's main job)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.options import CONFIG, SET, build_config
from mctsep.cli.progress import task_progress
from mctsep.cli.tables import print_table
from mctsep.config import (
    RUN_PRESETS,
    ConfigError,
    RunConfig,
    apply_overrides,
    demo_config,
)
from mctsep.core.layout import RunLayout

console = Console()


def run(
    out: Path | None = typer.Option(None, "--out", help="New run folder."),
    resume: Path | None = typer.Option(None, "--resume", help="Continue this run folder."),
    config: Path | None = CONFIG,
    preset: str | None = typer.Option(
        None, help=f"A whole run's preset: {', '.join(RUN_PRESETS)} (default: cpu)."
    ),
    sets: list[str] = SET,
    env: str | None = typer.Option(
        None, "--env", help="A registered environment (default: alfworld)."
    ),
    model: str | None = typer.Option(None, help="HF model folder (default: SmolLM2-135M)."),
    iterations: int | None = typer.Option(None, min=0, help="T, the MCTS-EP iterations."),
    workers: int | None = typer.Option(None, min=1, help="Ray workers for search (1: no Ray)."),
    ray_address: str | None = typer.Option(
        None, help="An existing Ray cluster ('auto' or host:port); default: a local Ray."
    ),
    force: bool = typer.Option(False, "--force", help="Empty --out first and start over."),
) -> None:
    """Run MCTS-EP: expert SFT, then T x (search -> SFT on B -> DPO on P), evaluating each.

    With --resume, only parallel.* may change (--workers, --ray-address, --set parallel.X=...):
    where the searches run does not change what they find, so a run started on a laptop can be
    continued on a cluster."""
    scale = {"parallel.workers": workers, "parallel.ray_address": ray_address}
    if resume is not None:
        from mctsep.pipeline import load_config

        if config is not None or preset is not None or env or model or iterations:
            raise ConfigError("--resume continues a run with its own config.yaml: drop --config, "
                              "--preset, --env, --model and --iterations (or start a new --out)")
        bad = [s for s in sets if not s.startswith("parallel.")]
        if bad:
            raise ConfigError(f"--resume with --set {bad[0]}: only parallel.* may change when "
                              "a run continues (start a new --out to change the rest)")
        if force:
            raise ConfigError("--resume continues a run; --force starts one over: choose one")
        cfg, root = load_config(resume), resume
        cfg = apply_overrides(cfg, {k: v for k, v in scale.items() if v is not None},
                              where="option")
        cfg = apply_overrides(cfg, sets) if sets else cfg
    else:
        if out is None:
            raise ConfigError("give --out DIR for a new run, or --resume DIR to continue one")
        if RunLayout(out).config.exists() and not force:
            raise ConfigError(f"{out} already holds a run: continue it with --resume {out}, or "
                              "pass --force to start it over")
        cfg = build_config(config, preset, sets, default_preset="cpu", env=env, flags={
            "policy.model": model, "loop.iterations": iterations, **scale,
        })
        root = out
    execute(cfg, root, force=force)


def execute(cfg: RunConfig, root: Path, force: bool = False) -> None:
    """Check everything cheap, claim the folder (its settings, one writer), then run."""
    from mctsep.core.folder import ensure_writable
    from mctsep.pipeline import Pipeline
    from mctsep.provenance import claim, run_settings

    start = time.perf_counter()
    ensure_writable(root)
    with task_progress(console) as bars:
        say = lambda m: bars.console.print(m, highlight=False)  # noqa: E731
        pipeline = Pipeline(cfg, root, say=say, bars=bars)  # validates before writing
        with claim(root, "run", run_settings(cfg), force=force):
            pipeline.run()
    print_table(console, stage_table(root))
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
    from mctsep.pipeline import load_config  # a folder's config, keys added since included

    cfg = load_config(out) if layout.config.exists() else demo_config(env)
    console.print(f"demo: SmolLM2-135M on {cfg.env.name} tasks -> {out} "
                  f"(eval {cfg.loop.eval_limit} {cfg.loop.eval_split} tasks per stage)",
                  highlight=False)
    execute(cfg, out)
