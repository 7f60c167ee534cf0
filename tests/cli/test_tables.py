"""Tables written to a log (not a terminal) keep every cell whole, as markdown."""

from __future__ import annotations

import io

from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table


def test_a_table_in_a_log_is_markdown_with_whole_cells() -> None:
    out = io.StringIO()
    console = Console(file=out, width=80, force_terminal=False)
    table = Table(title="stages")
    for col in ("stage", "95% CI", "held-out pref. acc."):
        table.add_column(col)
    long = "after MCTS-EP iteration 12 with a very long label that would be cut at 80 columns"
    table.add_row(long, "0.00-0.18", "0.62 -> 0.59")
    print_table(console, table)
    text = out.getvalue()
    assert long in text and "0.00-0.18" in text and "…" not in text
    assert any(line.startswith("| after MCTS-EP") for line in text.splitlines())


def test_a_pipe_in_a_header_or_cell_is_escaped_and_the_title_stands_alone() -> None:
    out = io.StringIO()
    table = Table(title="what the search yielded")
    for col in ("iteration", "|B|", "|P|"):
        table.add_column(col)
    table.add_row("1", "115", "a|b")
    print_table(Console(file=out, width=80, force_terminal=False), table)
    lines = out.getvalue().splitlines()
    assert lines[0] == "what the search yielded"
    header = next(line for line in lines if "iteration" in line)
    # four unescaped bars: the two edges and two column breaks, none inside "|B|" or "|P|"
    assert header.replace("\\|", "").count("|") == 4
    assert "\\|B\\|" in header and "\\|P\\|" in header
    row = next(line for line in lines if line.startswith("| 1"))
    assert "a\\|b" in row and row.replace("\\|", "").count("|") == 4
