"""``mctsep report``: render a run folder as an offline HTML page (plots, tables, trees)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

console = Console()


def report(
    run: Path = typer.Argument(..., help="A run folder (the --out of a training run); with "
                               "--tables also an archive (results/<date>-<name>/run)."),
    tables: bool = typer.Option(False, "--tables", help="Print the run's stage and wall-time "
                                "tables instead (markdown when piped: a results README's table)."),
) -> None:
    """Write report.html, plots/ and trees/ inside RUN; open report.html in any browser."""
    from mctsep.archive import is_archive

    if tables and is_archive(run):
        import tempfile

        from mctsep.archive import unpack

        # read from a scratch copy: the archive's files are gzipped, and a committed results
        # folder gets no report files written into it
        with tempfile.TemporaryDirectory(prefix="mctsep-tables-") as scratch:
            unpack(run, Path(scratch), link=False)
            print_tables(Path(scratch), f"archived run ({run})")
        return
    if tables:
        print_tables(run)
        return
    if is_archive(run):
        raise typer.BadParameter(f"{run} is an archive: unpack it first (mctsep archive unpack "
                                 f"{run} DIR, then mctsep report DIR), or print its tables with "
                                 "--tables", param_hint="RUN")
    from mctsep.report import build_report

    with console.status("drawing the report"):
        out = build_report(run)
    trees = len(list((run / "trees").glob("*.html"))) if (run / "trees").is_dir() else 0
    console.print(f"report -> {out} ({trees} tree pages in {run / 'trees'})", highlight=False)


def print_tables(run: Path, title: str | None = None) -> None:
    """The stage table (a demo's beside its reference runs, as the demo printed it), the
    paper's per-type tables and the search's yield, and the wall-time table of ``run``."""
    from mctsep.cli.paper_tables import search_table, steps_table, type_table
    from mctsep.cli.run_cmd import stage_table, timings_table
    from mctsep.cli.tables import print_table
    from mctsep.reference import with_reference_rows
    from mctsep.report.data import check_run_dir, load_run

    check_run_dir(run)
    references = [(ref.label, stage_table(ref.run.root)) for ref in load_run(run).references]
    table = stage_table(run, title)
    print_table(console, with_reference_rows(table, *references) if references else table)
    for more in (type_table(run), steps_table(run), search_table(run)):
        if more.row_count:
            print_table(console, more)
    print_table(console, timings_table(run))
