"""Write the run's tables into this folder's README, from the run's files (never typed):

    python results/2026-12-24-alfworld-reference/update_tables.py

Runs `mctsep report <folder> --tables` (markdown when piped) for each archive below and puts its
output between the README's `<!-- tables FOLDER -->` and `<!-- /tables FOLDER -->` lines (the
run's own block is the bare `<!-- tables -->`), so the README's numbers are the archive's.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# The run as the paper's protocol ran it; iteration 2 carried from five passes over B in
# iteration 1 (loop.carry: after_sft_on_b), on B2 alone; and the chain the headline comes from,
# the same over B1 and B2 (loop.b_scope: all).
FOLDERS = ("run", "branch_it2", "branch_it2_all")


def markers(folder: str) -> tuple[str, str]:
    name = "" if folder == "run" else f" {folder}"
    return f"<!-- tables{name} -->", f"<!-- /tables{name} -->"


def main() -> None:
    readme = HERE / "README.md"
    text = readme.read_text()
    for folder in FOLDERS:
        begin, end = markers(folder)
        if begin not in text or end not in text:
            sys.exit(f"{readme}: no {begin} ... {end} block: add one where {folder}'s tables go")
        tables = subprocess.run(
            [sys.executable, "-m", "mctsep", "report", os.path.relpath(HERE / folder),
             "--tables"], check=True, capture_output=True, text=True).stdout
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n{tables.strip()}\n{end}{tail}"
        print(f"{folder}: {len(tables.splitlines())} lines of tables")
    readme.write_text(text)
    print(f"{readme}: tables written")


if __name__ == "__main__":
    main()
