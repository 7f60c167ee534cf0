"""Tables that stay whole when the output is a log file, not a terminal.

A rich table squeezed into 80 columns cuts cells ("0.00-0…", "iterat…"); written to a pipe or a
file, a table is printed as markdown at its natural width instead, so every cell survives and the
lines paste into a README as they are: the title on a line of its own above the table, and a "|"
inside a header or cell ("|B|") escaped, which rich's markdown box leaves as a column break.
"""

from __future__ import annotations

from rich import box
from rich.console import Console
from rich.table import Table
from rich.text import Text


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
    # expand=False: the table takes its natural width within the wide console below
    flat = Table(box=box.MARKDOWN, expand=False, show_header=table.show_header)
    for column in table.columns:
        flat.add_column(_escape(column.header), justify=column.justify)
    for row in zip(*(list(column.cells) for column in table.columns), strict=True):
        flat.add_row(*(_escape(cell) for cell in row))
    # console.print(width=...) is capped at the console's own width, so a wide twin prints it.
    wide = Console(width=10_000, color_system=None, highlight=False)
    with wide.capture() as captured:
        if table.title:
            wide.print(_plain(table.title))
        wide.print(flat)
    # rich pads the box's blank top and bottom lines to the table's width: trailing spaces
    lines = [line.rstrip() for line in captured.get().splitlines()]
    console.file.write("\n".join(lines) + "\n")


def _plain(cell: object) -> object:
    return cell.plain if isinstance(cell, Text) else cell


def _escape(cell: object) -> object:
    """A markdown cell: "|" escaped; other renderables (none in mctsep's tables) as they are."""
    cell = _plain(cell)
    return cell.replace("|", "\\|") if isinstance(cell, str) else cell
