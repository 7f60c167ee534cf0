"""Tables that stay whole when the output is a log file, not a terminal.

A rich table squeezed into 80 columns cuts cells ("0.00-0…", "iterat…"); written to a pipe or a
file, a table is printed as markdown at its natural width instead, so every cell survives.
"""

from __future__ import annotations

from rich import box
from rich.console import Console
from rich.table import Table


def print_table(console: Console, table: Table, machine: bool = False) -> None:
    """``machine``: print the CPU line (model, cores, bf16 kernels) under the table, as every
    benchmark does: speed figures depend on it (docs/speed.md)."""
    _print(console, table)
    if machine:
        from mctsep.core.machine import describe

        console.print(describe(), highlight=False, soft_wrap=True)


def _print(console: Console, table: Table) -> None:
    if console.is_terminal:
        console.print(table)
        return
    table.box = box.MARKDOWN
    table.expand = False  # the table takes its natural width within the wide console below
    # console.print(width=...) is capped at the console's own width, so a wide twin prints it.
    Console(file=console.file, width=10_000, color_system=None, highlight=False).print(table)
