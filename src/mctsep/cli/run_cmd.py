"""``mctsep run`` (Algorithm 1 over a run directory) and ``mctsep demo`` (the README's main job)."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.options import CONFIG, MODE, SET, build_config
from mctsep.cli.progress import task_progress
from mctsep.cli.tables import print_table
from mctsep.config import (
    RUN_PRESETS,
    ConfigError,
    RunConfig,
    apply_overrides,
    demo_config,
)
from mctsep.core.errors import UserError
from mctsep.core.layout import RunLayout
from mctsep.evaluate.tables import summary_cells, summary_columns

if TYPE_CHECKING:  # the report's reader is imported when the table is drawn
    from mctsep.pipeline import Pipeline
    from mctsep.reference import Reference
    from mctsep.report.data import Run, Stage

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
    mode: str | None = MODE,
    model: str | None = typer.Option(None, help="HF model folder (default: SmolLM2-135M)."),
    iterations: int | None = typer.Option(None, min=0, help="T, the MCTS-EP iterations."),
    workers: int | None = typer.Option(None, min=1, help="Ray workers for search (1: no Ray)."),
    ray_address: str | None = typer.Option(
        None, help="An existing Ray cluster ('auto' or host:port); default: a local Ray."
    ),
    force: bool = typer.Option(False, "--force", help="Empty --out first and start over."),
    archive: Path | None = typer.Option(
        None, "--archive", help="Also pack the run into this folder after every stage (gzipped "
        "files, 16-bit adapters: small enough to commit); --resume ARCHIVE continues it."),
    imitation_from: Path | None = typer.Option(
        None, "--imitation-from", help="Take phase 1 (D_expert, expert SFT and its evaluation, "
        "the base model's evaluation) from this run folder or archive instead of running it; "
        "refused unless the two configs agree on every setting phase 1 reads."),
    pack_every: float = typer.Option(
        20.0, "--pack-every", min=0, metavar="MINUTES", help="With an archive, also pack inside "
        "a search or an evaluation this often, as trees and episodes finish (0: after each "
        "stage only), so a machine gone mid-stage loses at most that much once committed."),
    only: list[str] = typer.Option(
        [], "--only", metavar="STAGE", help="Run just this stage now (repeatable; names as in "
        "timings.json, e.g. 'eval: base model'), the others left for a later --resume. Why: "
        "searches and evaluations resume task by task on any machine, training only on the one "
        "that checkpointed it, so a session's last half hour suits an evaluation."),
) -> None:
    """Run MCTS-EP: expert SFT, then T x (search -> SFT on B -> DPO on P), evaluating each.

    With --resume, only parallel.* may change (--workers, --ray-address, --set parallel.X=...):
    where the searches run does not change what they find, so a run started on a laptop can be
    continued on a cluster. --resume ARCHIVE (a folder `--archive` wrote) unpacks the run into
    --out (default: the folder it was packed from), continues it, and keeps packing into
    ARCHIVE; --resume DIR in place keeps packing into the archive DIR was last packed into or
    unpacked from."""
    scale = {"parallel.workers": workers, "parallel.ray_address": ray_address}
    if resume is not None:
        from mctsep.archive import POINTER, is_archive, recorded_run, remembered, unpack
        from mctsep.pipeline import load_config

        if is_archive(resume):
            archive = archive or resume
            target = out or recorded_run(resume)
            written = unpack(resume, target)
            console.print(f"unpacked {resume} -> {target} ({written} files)", highlight=False)
            resume = target
        elif out is not None:
            raise ConfigError("--resume DIR continues DIR in place: drop --out (it names where "
                              "to unpack only when DIR is an archive)")
        elif archive is None and (archive := remembered(resume)) is not None:
            console.print(f"packing into {archive} as before ({resume / POINTER}; --archive "
                          "DEST packs elsewhere)", highlight=False)
        if config is not None or preset is not None or env or mode or model or iterations:
            raise ConfigError("--resume continues a run with its own config.yaml: drop --config, "
                              "--preset, --env, --mode, --model and --iterations (or start a "
                              "new --out)")
        bad = [s for s in sets if not s.startswith("parallel.")]
        if bad:
            raise ConfigError(f"--resume with --set {bad[0]}: only parallel.* may change when "
                              "a run continues (start a new --out to change the rest)")
        if force:
            raise ConfigError("--resume continues a run; --force starts one over: choose one")
        if imitation_from is not None:
            raise ConfigError("--imitation-from starts a new run; a resumed run keeps the phase 1 "
                              "it has (its adopted.json records where one came from)")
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
            "env.mode": mode, "policy.model": model, "loop.iterations": iterations, **scale,
        })
        root = out
    execute(cfg, root, force=force, archive=archive, imitation_from=imitation_from,
            only=only or None, pack_every=60 * pack_every or None)


def execute(cfg: RunConfig, root: Path, force: bool = False, archive: Path | None = None,
            then: Callable[[Pipeline], Table] | None = None,
            imitation_from: Path | None = None, only: list[str] | None = None,
            pack_every: float | None = None) -> None:
    """Check everything cheap, claim the folder (its settings, one writer), then run.

    ``then``: more work in the claimed folder once the run is done, returning the table printed
    in place of ``stage_table`` (the demo evaluates a reference run's adapters there)."""
    from mctsep.core.folder import ensure_writable
    from mctsep.pipeline import Pipeline
    from mctsep.provenance import claim, run_settings

    start = time.perf_counter()
    ensure_writable(root)
    with task_progress(console) as bars:
        say = lambda m: bars.console.print(m, highlight=False)  # noqa: E731
        pipeline = Pipeline(cfg, root, say=say, bars=bars, archive=archive,
                            imitation_from=imitation_from,
                            pack_every=pack_every)  # validates first
        if only is not None:
            pipeline.check_only(only)
        with claim(root, "run", run_settings(cfg), force=force):
            pipeline.run(only)
            summary = stage_table(root) if then is None else then(pipeline)
    print_table(console, summary)
    print_table(console, timings_table(root))
    try:
        from mctsep.report import build_report

        console.print(f"report: {build_report(root)}", highlight=False)
    except ImportError:
        pass
    console.print(f"run finished in {time.perf_counter() - start:.0f} s -> {root}",
                  highlight=False)


def stage_table(root: Path, title: str | None = None) -> Table:
    """Every evaluated stage side by side, from the run's files (read as the report reads them,
    so a damaged file leaves its row out instead of hiding the table): success rate and steps,
    led by the mean reward x 100 and its 95% interval where the run's headline is a reward."""
    from mctsep.report.data import load_run

    run = load_run(root)
    reward = run.metric == "reward"
    table = Table(title=title or f"measured on this machine ({root})")
    for col in (*summary_columns(reward), VS_EXPERT, "|B|", "|P|", "held-out pref. acc."):
        table.add_column(col, justify="left" if col == "stage" else "right")
    expert = next((s for s in run.stages if s.iteration == 0 and s.report is not None), None)
    for stage in run.stages:
        if stage.report is not None:
            table.add_row(stage.summary, *summary_cells(stage.report["overall"], reward),
                          _versus(expert, stage), *_search_cells(run, stage))
    return table


# The question a run asks of each stage, answered task by task (mctsep.evaluate.paired): the
# headline's mean difference from the evaluation after expert SFT, with its 95% interval.
VS_EXPERT = "vs expert SFT (paired 95%)"


def _versus(expert: Stage | None, stage: Stage) -> str:
    """``stage`` minus the expert-SFT stage on the headline (reward x 100 or success), over the
    tasks both played; "-" for that stage itself and where episodes are missing."""
    from mctsep.evaluate.paired import compare

    if expert is None or stage is expert:
        return "-"
    try:
        result = compare(expert.eval_path.parent, stage.eval_path.parent)
    except UserError:  # CompareError, or an episode file damaged since: the row stays
        return "-"
    d = result.differences[0]
    return f"{d.diff:+{d.spec}} ({d.span})"


def timings_table(root: Path) -> Table:
    """Wall time of every stage that ran (``timings.json``), summed over resumed attempts; a
    stage adopted from another run (``mctsep.adopt``) shows the time the source spent on it."""
    from mctsep.adopt import adopted_seconds, recorded_source

    path = RunLayout(root).timings
    try:
        timings = json.loads(path.read_text()) if path.is_file() else {}
    except ValueError:
        timings = {}
    adopted = adopted_seconds(root)
    # a run resumed from its archive may have run each stage on another machine
    table = Table(title="wall time per stage (summed over resumed attempts)")
    table.add_column("stage")
    table.add_column("minutes", justify="right")
    for stage, seconds in timings.items():
        if stage in adopted:
            table.add_row(f"{stage} (adopted from {recorded_source(root)})",
                          f"{adopted[stage] / 60:.1f}")
        else:
            table.add_row(stage, f"{seconds / 60:.1f}")
    return table


def _search_cells(run: Run, stage: Stage) -> tuple[str, str, str]:
    """|B|, |P| and held-out preference accuracy of the data a stage was trained on: an
    iteration's final stage shows all three; its row after SFT on B (the "w/o DPO" ablation)
    shows only |B|, since P has not been trained on yet; the "w/o B" row trained on no B but on
    iteration 1's P, with its own held-out accuracy (from the expert-SFT adapter)."""
    it = next((i for i in run.iterations if i.index == stage.iteration), None)
    if it is None or it.index == 0:
        return "-", "-", "-"
    b, p = ("-" if n is None else str(n) for n in (it.b, it.p))
    if stage.without_b:
        return "-", p, _held_out_accuracy(run.without_b.preference if run.without_b else None)
    if stage.before_dpo:
        return b, "-", "-"
    return b, p, _held_out_accuracy(it.preference)


def _held_out_accuracy(pref: dict[str, Any] | None) -> str:
    """Held-out preference accuracy before -> after DPO (preference.json), "-" if not known."""
    before, after = ((pref or {}).get(k) or {} for k in ("before", "after"))
    values = [before.get("accuracy"), after.get("accuracy")]
    if not all(isinstance(v, int | float) for v in values):
        return "-"
    return f"{values[0]:.2f} -> {values[1]:.2f}"


def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Run folder (resumes if present)."),
    env: str | None = typer.Option(
        None, help="alfworld, generated or webshop (default: alfworld when ALFWORLD_DATA is "
        "set, else generated)."
    ),
    reference: Path | None = typer.Option(
        None, "--reference", help="A reference run's archive (results/<date>-<env>-reference/"
        "run, or the results folder: the archive its HEADLINE names) whose adapters after "
        "expert SFT and its final one are evaluated beside the demo's own stages (default: the "
        "newest committed one for the environment)."),
    no_reference: bool = typer.Option(
        False, "--no-reference", help="Only the demo's own stages: no reference run's rows."),
) -> None:
    """The main job on the embedded default: base model, after expert SFT, after one MCTS-EP
    iteration, as one table, plus the report. Where a reference run is committed, its adapters
    after expert SFT and its final one are evaluated on the same tasks too, each row
    labelled with where it came from ("this demo: ..." or "reference run (results/...): ..."):
    the demo's one small iteration proves every stage runs, the reference shows the effect."""
    env = env or ("alfworld" if os.environ.get("ALFWORLD_DATA") else "generated")
    layout = RunLayout(out)
    from mctsep.pipeline import load_config  # a folder's config, keys added since included

    cfg = load_config(out) if layout.config.exists() else demo_config(env)
    console.print(f"demo: SmolLM2-135M on {cfg.env.name} tasks -> {out} "
                  f"(eval {cfg.loop.eval_limit} {cfg.loop.eval_split} tasks per stage)",
                  highlight=False)
    if no_reference and reference is not None:
        raise ConfigError("--reference PATH and --no-reference: choose one")
    ref: Reference | None = None
    if not no_reference:  # before the long stages: a bad --reference fails at once
        from mctsep.reference import plan_reference

        ref = plan_reference(cfg, reference,
                             say=lambda m: console.print(m, style="dim", highlight=False))
    if ref is None:
        execute(cfg, out)
        return

    def beside_reference(pipeline: Pipeline) -> Table:
        from mctsep.core.errors import UserError
        from mctsep.reference import evaluate_reference, with_reference_rows

        try:
            folder = evaluate_reference(pipeline, ref)
        except UserError as exc:  # the demo's own rows are measured: print them regardless
            pipeline.say(f"{ref.label} left out: {exc}")
            return stage_table(out)
        return with_reference_rows(stage_table(out), (ref.label, stage_table(folder)))

    execute(cfg, out, then=beside_reference)
