"""Published ALFWorld text results the paper's Tables 1-2 print, for comparison tables.

Each row: method, model, attempts, and per column ("All" first, then the task types in the
paper's order) a success rate and, where published, mean steps.
"""

from __future__ import annotations

from typing import Any

# The paper's text-only rows (Tables 1-2). Its ALFWorld test split is the unseen one (134 games);
# Reflexion's numbers come from repeated attempts, every other row from a single attempt.
PAPER_SPLIT = "valid_unseen (134 games, as in the paper's code)"
PAPER_ROWS: tuple[dict[str, Any], ...] = (
    {"method": "BUTLER", "model": "BUTLER (seq2seq)", "attempts": "1",
     "success": [0.26, 0.31, 0.41, 0.69, 0.27, 0.12, 0.29], "steps": None},
    {"method": "ReAct", "model": "GPT-3 (text-davinci-002)", "attempts": "1",
     "success": [0.54, 0.71, 0.65, 0.62, 0.44, 0.28, 0.35],
     "steps": [20.6, 18.1, 18.8, 18.2, 23.2, 23.7, 25.5]},
    {"method": "Reflexion", "model": "GPT-3", "attempts": "several (with reflection)",
     "success": [0.91, 0.96, 1.00, 0.81, 0.83, 0.94, 0.88],
     "steps": [18.7, 17.4, 17.0, 19.4, 21.6, 16.9, 21.6]},
    {"method": "MCTS-EP (paper)", "model": "Llama-3.1-8B-Instruct", "attempts": "1",
     "success": [0.92, 1.00, 1.00, 0.91, 0.80, 1.00, 0.67],
     "steps": [10.2, 11.5, 9.2, 12.3, 8.8, 8.7, 11.8]},
)
