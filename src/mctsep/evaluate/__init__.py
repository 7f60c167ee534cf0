"""Single-attempt evaluation (``play``) and its tables, whose columns come from the environment."""

from mctsep.evaluate.play import Episode, evaluate, play
from mctsep.evaluate.tables import (
    columns_of,
    comparison_table,
    markdown_table,
    summarise,
    wilson,
)

__all__ = [
    "Episode",
    "columns_of",
    "comparison_table",
    "evaluate",
    "markdown_table",
    "play",
    "summarise",
    "wilson",
]
