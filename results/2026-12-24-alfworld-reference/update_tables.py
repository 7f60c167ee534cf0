"""Write the run's tables into this folder's README, from the run's files (never typed):

    python results/2026-12-24-alfworld-reference/update_tables.py

Runs `mctsep report run --tables` (markdown when piped) and puts its output between the README's
`<!-- tables -->` and `<!-- /tables -->` lines, so the README's numbers are the archive's.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BEGIN, END = "<!-- tables -->", "<!-- /tables -->"


def main() -> None:
    tables = subprocess.run(
        [sys.executable, "-m", "mctsep", "report", os.path.relpath(HERE / "run"), "--tables"],
        check=True, capture_output=True, text=True).stdout
    readme = HERE / "README.md"
    text = readme.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(f"{head}{BEGIN}\n{tables.strip()}\n{END}{tail}")
    print(f"{readme}: tables written ({len(tables.splitlines())} lines)")


if __name__ == "__main__":
    main()
