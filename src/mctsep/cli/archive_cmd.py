"""``mctsep archive pack | unpack``: a run folder small enough to commit, and back.

``mctsep run --archive DEST`` packs after every stage by itself; these commands are for a run
started without it, or stopped between two stages' packs (a search or an evaluation resumes per
task, so packing a stopped run keeps every finished tree and episode).
"""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from mctsep.archive import pack, recorded_run, unpack

app = typer.Typer(help="Pack a run folder to commit it; unpack it to continue it.",
                  no_args_is_help=True)
console = Console(soft_wrap=True)  # paths stay whole when piped


@app.command("pack")
def pack_cmd(
    run: Path = typer.Argument(..., help="The run folder (a `mctsep run --out`)."),
    dest: Path = typer.Argument(..., help="The archive folder (new, or packed before)."),
    adapter_dtype: str = typer.Option("float16", help="16-bit dtype for float32 adapters "
                                      "(float16 or bfloat16)."),
    base: Path | None = typer.Option(None, "--base", help="The archive a branch was made from "
                                     "(`mctsep branch`): files it holds unchanged are "
                                     "referenced, not stored again. Commit the two together."),
) -> None:
    """Gzip every JSON file, store adapters in 16 bits; only what changed since the last pack."""
    result = pack(run, dest, adapter_dtype, base=base)
    shared = f", {result.shared} in the base archive" if result.shared else ""
    console.print(f"{dest}: {result.written} files written, {result.unchanged} unchanged, "
                  f"{result.removed} removed{shared}, {result.bytes / 2**20:.1f} MB",
                  highlight=False)


@app.command("unpack")
def unpack_cmd(
    dest: Path = typer.Argument(..., help="An archive folder."),
    run: Path | None = typer.Argument(None, help="Where to restore the run folder (default: "
                                      "the folder it was packed from)."),
) -> None:
    """Restore the run folder; `mctsep run --resume RUN` then continues it."""
    target = run or recorded_run(dest)
    written = unpack(dest, target)
    console.print(f"{target}: {written} files restored; continue with "
                  f"`mctsep run --resume {target}`", highlight=False)
