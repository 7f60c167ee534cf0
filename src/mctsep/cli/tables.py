"""Tables that stay whole when the output is a log file, not a terminal.

A rich table squeezed into 80 columns cuts cells ("0.00-0…", "iterat…"); written to a pipe or a
file, a table is printed as markdown at its natural width instead, so every cell survives.
"""

from __future__ import annotations

from rich import box
from rich.console import Console
from rich.table import Table


def print_table(console: Console, table: Table) -> None:
    if console.is_terminal:
        console.print(table)
        return
    table.box = box.MARKDOWN
    table.expand = False
    table.min_width = None
    wide = sum(len(str(c.header)) + 3 for c in table.columns)
    wide += sum(max((len(str(x)) for x in c._cells), default=0) + 3 for c in table.columns)
    console.print(table, width=max(wide, 40), overflow="ignore", crop=False, soft_wrap=False)
