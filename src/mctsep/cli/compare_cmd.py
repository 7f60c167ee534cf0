"""``mctsep compare BEFORE AFTER``: two evaluations of the same tasks, task by task."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table

console = Console()


def compare(
    before: Path = typer.Argument(..., help="An evaluation folder (a run's iter_0/eval, ...)."),
    after: Path = typer.Argument(..., help="An evaluation of the same tasks to compare with it."),
    resamples: int = typer.Option(10_000, min=100, help="Bootstrap resamples over tasks."),
    seed: int = typer.Option(0, help="The bootstrap's seed."),
) -> None:
    """AFTER - BEFORE over the tasks both played: each mean, their difference and its paired 95%
    bootstrap interval over tasks, and how many tasks went up, down or stayed. Reads run
    folders and archives alike; a stage still running counts the tasks it has played."""
    from mctsep.evaluate.paired import compare as paired

    result = paired(before, after, resamples=resamples, seed=seed)
    console.print(f"before: {before}\nafter:  {after}", highlight=False, soft_wrap=True)
    table = Table(title=f"after - before, paired over the {result.tasks} tasks both played")
    for col in ("measure", "before", "after", "after - before", "95% interval", "resolved"):
        table.add_column(col, justify="left" if col == "measure" else "right")
    for d in result.differences:
        f = d.spec
        table.add_row(d.measure, f"{d.before:{f}}", f"{d.after:{f}}", f"{d.diff:+{f}}", d.span,
                      "yes" if d.resolved else "no")
    print_table(console, table)
    head = result.differences[0].measure.split(" ")[0]
    console.print(f"{head} up on {result.up} tasks, down on {result.down}, the same on "
                  f"{result.same}", highlight=False)
    if result.only_before or result.only_after:
        console.print(f"left out: {result.only_before} tasks only before played, "
                      f"{result.only_after} only after", highlight=False)
