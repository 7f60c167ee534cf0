"""Published WebShop results for comparison tables: the paper's Table 4 and its ablation.

The paper reports the average reward over IPR's 200 test episodes (section 4, Metrics) and takes
its baselines from IPR (Xiong et al., 2024): WebShop's human instructions on its full product
set, not the 1000-product small set mctsep runs offline, so the rows sit beside ours for
orientation, not as a like-for-like comparison. Only the overall reward is published (no
per-category numbers, no success rate), so every other cell is None.
"""

from __future__ import annotations

from typing import Any

PAPER_SPLIT = "test (200 episodes of human goals, full product set, as in IPR)"


def _row(method: str, model: str, reward: float, attempts: str = "1") -> dict[str, Any]:
    return {"method": method, "model": model, "attempts": attempts,
            "reward": [reward, None, None, None, None, None], "success": None, "steps": None}


PAPER_ROWS: tuple[dict[str, Any], ...] = (
    _row("PPO (IPR's table)", "Llama-2-7B", 0.64),
    _row("RFT (IPR's table)", "Llama-2-7B", 0.63),
    _row("SFT (IPR's table)", "Llama-3-8B", 0.61),
    _row("ETO (IPR's table)", "Llama-3-8B", 0.66),
    _row("IPR", "Llama-3-8B", 0.72),
    _row("ReAct", "GPT-3 (text-davinci-002)", 0.66),
    _row("Reflexion", "GPT-3", 0.35, "several (with reflection)"),
    _row("ReAct", "GPT-4o", 0.54),
    _row("ReAct", "Claude 3.7", 0.43),
    _row("MCTS-EP (paper)", "Llama-3.1-8B-Instruct", 0.81),
    _row("MCTS-EP w/o fine-tuning on B (paper)", "Llama-3.1-8B-Instruct", 0.61),
    _row("MCTS-EP w/o DPO (paper)", "Llama-3.1-8B-Instruct", 0.68),
)
