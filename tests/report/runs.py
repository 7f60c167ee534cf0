"""Synthetic run folders for the report tests, written with the project's own writers.

Eval reports come from ``mctsep.evaluate.summarise`` on made-up episodes, trees from a real MCTS
on the fake world (tests/search/fakes.py) saved with ``Tree.save``, summary rows from
``mctsep.collect.summarise``, so the report is tested against the formats the pipeline writes.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

from mctsep.collect import summarise as task_yield
from mctsep.config import search_preset
from mctsep.core.atomic import write_json
from mctsep.core.layout import RunLayout
from mctsep.envs.alfworld import PAPER_TASK_TYPES
from mctsep.envs.registry import slug_of
from mctsep.evaluate.play import Episode, summarise
from mctsep.reference import FOLDER, label_of, row_label, stage_name
from mctsep.search.mcts import MCTS
from mctsep.search.tree import Tree
from tests.search.fakes import TASK, FakeEnv, FakePolicy

TASKS_PER_TYPE = 3  # 18 tasks per evaluation
# Wins per stage out of 18; the overall success rates are 2/18, 9/18, 15/18 -> 0.11, 0.50, 0.83,
# and 12/18 -> 0.67 after SFT on B, before DPO (iter_1/eval_sft, where a run writes it), 11/18
# -> 0.61 after iteration 1's DPO from the expert-SFT adapter (ablation/without_b/eval: "w/o B").
WINS = {"base": 2, "iter_0": 9, "iter_1_sft": 12, "iter_1": 15, "without_b": 11}
# A WebShop-like run: (wins out of 10, reward of a lost episode) per stage.
SHOP_TYPES = ("beauty", "electronics", "fashion", "garden", "grocery")
SHOP = {"base": (1, 0.2), "iter_0": (3, 0.4), "iter_1_sft": (4, 0.5), "iter_1": (6, 0.6)}
GOOD = {"go a": 3.0, "take key": 3.0, "open door": 3.0}
MISLEADING = {"go b": 2.0, "go a": 1.5, "take key": 3.0, "open door": 3.0}


def episodes(wins: int) -> list[Episode]:
    out = []
    k = 0
    for t, task_type in enumerate(PAPER_TASK_TYPES):
        for j in range(TASKS_PER_TYPE):
            won = k < wins
            steps = 8 + (3 * t + j) % 7 if won else 50
            out.append(Episode(f"{task_type}-{j}", task_type, won, steps, 1.0 if won else 0.5))
            k += 1
    return out


def eval_report(stage: str) -> dict[str, Any]:
    return summarise(episodes(WINS[stage]), {"model": "SmolLM2-135M-Instruct", "stage": stage,
                                             "split": "valid_seen", "max_steps": 50,
                                             "attempts": 1})


def shop_episodes(stage: str) -> list[Episode]:
    """2 goals per category; the first ``wins`` won, the rest with partial rewards that differ."""
    wins, partial = SHOP[stage]
    return [Episode(f"{t}-{j}", t, k < wins, 6 + k,
                    1.0 if k < wins else partial * (1 + k % 2) / 2)
            for k, (t, j) in enumerate((t, j) for t in SHOP_TYPES for j in range(2))]


def shop_report(stage: str, metric: str | None = "reward") -> dict[str, Any]:
    """A WebShop-like eval.json over ``shop_episodes``, so the reward's interval is not a
    point. ``metric`` None: meta written without it."""
    eps = shop_episodes(stage)
    meta = {"model": "SmolLM2-135M-Instruct", "stage": stage, "split": "test", "max_steps": 15,
            "attempts": 1}
    return summarise(eps, meta if metric is None else {**meta, "metric": metric}, SHOP_TYPES)


def sft_log(steps: int = 60, start: float = 2.4) -> list[dict[str, Any]]:
    log: list[dict[str, Any]] = [
        {"loss": start * math.exp(-s / 25) + 0.3, "grad_norm": 1.2, "learning_rate": 2e-4,
         "epoch": s / steps, "step": s}
        for s in range(5, steps + 1, 5)
    ]
    log.append({"train_runtime": 12.5, "train_loss": 0.9, "epoch": 1.0, "step": steps})
    return log


def dpo_log(steps: int = 40, accuracies: bool = True) -> list[dict[str, Any]]:
    log: list[dict[str, Any]] = []
    for s in range(2, steps + 1, 2):
        entry = {"loss": 0.69 * math.exp(-s / 30), "rewards/margins": 0.05 * s,
                 "rewards/chosen": 0.02 * s, "rewards/rejected": -0.03 * s,
                 "learning_rate": 5e-6, "epoch": s / steps, "step": s}
        if accuracies:
            entry["rewards/accuracies"] = min(1.0, 0.5 + s / 60)
        log.append(entry)
    log.append({"train_runtime": 8.0, "train_loss": 0.4, "epoch": 1.0, "step": steps})
    return log


SEARCH = search_preset("tiny", max_moves=8)


def search_tree(weights: dict[str, float]) -> Tree:
    return MCTS(FakeEnv(), FakePolicy(weights), SEARCH).search(TASK)


def write_search(folder: Path, weights: dict[str, float], extra_tasks: int = 5) -> Tree:
    """trees/, summary.json and the JSONL files of one `mctsep search` folder."""
    tree = search_tree(weights)
    tree.save(folder / "trees" / f"{slug_of(TASK)}.json")
    rows = [asdict(task_yield(tree, SEARCH, False))]
    for k in range(extra_tasks):  # more tasks, so the box plots have a spread
        rows.append({"task": f"made/up/{k}", "task_type": PAPER_TASK_TYPES[k % 6],
                     "won": k % 2 == 0, "success_found": k % 3 != 2, "trajectories": k % 3,
                     "pairs": 2 * k + 1, "env_steps": 40 + 13 * k, "policy_calls": 90 + 21 * k,
                     "seconds": 3.5 + 1.7 * k, "nodes": 30 + 4 * k, "resumed": k == 4})
    (folder / "summary.json").write_text(json.dumps(rows, indent=1))
    b = sum(r["trajectories"] for r in rows)
    p = sum(r["pairs"] for r in rows)
    (folder / "trajectories.jsonl").write_text('{"task": {}}\n' * b)
    (folder / "sft.jsonl").write_text('{"messages": []}\n' * (3 * b))
    (folder / "dpo.jsonl").write_text('{"prompt": []}\n' * p)
    return tree


def full_run(root: Path, eval_sft: bool = False, without_b: bool = False) -> Path:
    """A run that finished iteration 1 and stopped inside iteration 2 (search and SFT only);
    ``eval_sft``: with iteration 1's evaluation after SFT on B (``loop.eval_sft_on_b``);
    ``without_b``: with the "w/o B" ablation's DPO logs and evaluation (``loop.eval_without_b``).
    """
    layout = RunLayout(root)
    root.mkdir(parents=True, exist_ok=True)
    layout.config.write_text("env: alfworld\nsearch:\n  preset: tiny\ntrain:\n  iterations: 3\n")
    write_json(layout.eval_base / "eval.json", eval_report("base"))
    it0 = layout.iteration(0)
    (it0 / "expert_sft.jsonl").parent.mkdir(parents=True)
    (it0 / "expert_sft.jsonl").write_text('{"messages": []}\n' * 42)
    write_json(it0 / "sft_log.json", sft_log())
    write_json(layout.eval(0) / "eval.json", eval_report("iter_0"))
    it1 = layout.iteration(1)
    write_search(layout.search(1), GOOD)
    write_json(it1 / "sft_log.json", sft_log(30, 1.2))
    write_json(it1 / "dpo_log.json", dpo_log())
    write_json(it1 / "preference.json", {"before": {"accuracy": 0.55, "margin": 0.01},
                                    "after": {"accuracy": 0.875, "margin": 0.42}, "rows": 16})
    write_json(layout.eval(1) / "eval.json", eval_report("iter_1"))
    if eval_sft:
        write_json(layout.eval_sft(1) / "eval.json", eval_report("iter_1_sft"))
    if without_b:
        write_without_b(layout)
    it2 = layout.iteration(2)
    write_search(layout.search(2), MISLEADING, extra_tasks=3)
    write_json(it2 / "sft_log.json", sft_log(20, 0.8))
    write_json(it2 / "dpo_log.json", dpo_log(10, accuracies=False))  # a log without accuracies
    return root


def write_without_b(layout: RunLayout) -> None:
    """The files of the "w/o B" ablation, as ``Pipeline.dpo_without_b`` and its eval write them."""
    write_json(layout.without_b / "dpo_log.json", dpo_log(12))
    write_json(layout.without_b / "preference.json", {"before": {"accuracy": 0.5, "margin": 0.0},
                                                 "after": {"accuracy": 0.75, "margin": 0.2},
                                                 "rows": 16, "train_rows": 40,
                                                 "margin_reference": "start"})
    write_json(layout.eval_without_b / "eval.json", eval_report("without_b"))


def shop_run(root: Path, metric: str | None = "reward") -> Path:
    """A finished one-iteration WebShop run, evaluated after SFT on B too (``metric``: what the
    eval.json files say their headline is; None: files written before meta carried it)."""
    layout = RunLayout(root)
    root.mkdir(parents=True, exist_ok=True)
    layout.config.write_text("env:\n  name: webshop\nloop:\n  eval_sft_on_b: true\n")
    write_json(layout.eval_base / "eval.json", shop_report("base", metric))
    write_json(layout.eval(0) / "eval.json", shop_report("iter_0", metric))
    for stage, folder in (("base", layout.eval_base), ("iter_0", layout.eval(0)),
                          ("iter_1_sft", layout.eval_sft(1)), ("iter_1", layout.eval(1))):
        for e in shop_episodes(stage):  # the episode files too: the table compares them paired
            write_json(folder / "episodes" / f"{e.task}.json", e.to_json())
    write_search(layout.search(1), GOOD)
    write_json(layout.iteration(1) / "preference.json", {"before": {"accuracy": 0.5},
                                                    "after": {"accuracy": 0.75}, "rows": 8})
    write_json(layout.eval_sft(1) / "eval.json", shop_report("iter_1_sft", metric))
    write_json(layout.eval(1) / "eval.json", shop_report("iter_1", metric))
    return root


REFERENCE = "2026-12-20-alfworld-reference"  # a committed reference's results folder name
# The reference's adapters as the demo evaluates them: after expert SFT and after its last
# iteration, 10/18 -> 0.56 and 17/18 -> 0.94 on the demo's tasks.
REFERENCE_WINS = {0: 10, 3: 17}


def reference_evals(demo: Path, slug: str = REFERENCE, label: str | None = None,
                    shop: bool = False, record: bool = True) -> Path:
    """``<demo>/reference/<slug>/`` as ``reference.evaluate_reference`` leaves it: each adapter
    unpacked into iter_<i>/adapter and evaluated into iter_<i>/eval/eval.json, whose meta.stage
    is the row's label (``label``: how the demo named the reference, by default as a committed
    one trained on the demo's games; ``record`` False: files that do not say it). ``shop``:
    WebShop-like reports, as ``shop_run``'s. Returns the reference's folder."""
    layout = RunLayout(demo / FOLDER / slug)
    label = label or label_of(f"results/{slug}", "alfworld", "alfworld")
    for i, wins in REFERENCE_WINS.items():
        report = (shop_report("iter_0" if i == 0 else "iter_1") if shop else
                  summarise(episodes(wins), {"model": "SmolLM2-135M-Instruct",
                                             "split": "valid_seen", "max_steps": 50,
                                             "attempts": 1}))
        meta = {k: v for k, v in report["meta"].items() if k != "stage"}
        meta["adapter"] = str(layout.adapter(i))
        if record:
            meta["stage"] = row_label(label, stage_name(i))
        report["meta"] = meta
        layout.adapter(i).mkdir(parents=True)
        (layout.adapter(i) / "adapter_config.json").write_text("{}")
        write_json(layout.eval(i) / "eval.json", report)
    return layout.root
