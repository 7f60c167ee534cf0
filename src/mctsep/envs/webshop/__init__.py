"""WebShop (Yao et al., 2022) in text mode, offline, on the real 1000-product small set.

A faithful port of the benchmark's own code (``princeton-nlp/WebShop``), without its Flask
server, so that a state is plain data and a snapshot is exact and free:

    layout.py     where the files lie under $WEBSHOP_DATA (the official layout)
    unpack.py     ../shared/webshop -> that layout, once
    products.py   WebShop's load_products (seeded prices)
    goals.py      synthetic / human goals, WebShop's shuffle and test / eval / train split
    search.py     Lucene's BM25 and English analysis, as pyserini runs them (top-50 identical)
    pages.py      the search, results, item, sub-item and done pages, as its text env renders
    engine.py     the Env: search[...] / click[...], 15-step cap, exact snapshots
    reward.py     WebShop's goal reward (attributes, options, price, type), normalize.py
    expert.py     a scripted shopper that knows the goal (imitation data only)
    prompt.py     the policy's system turn for WebShop
    paper.py      the published rows (the paper's Table 4 and ablation)

docs/webshop.md has the fidelity notes, the split sizes and how the reward maps onto the
paper's outcome reward r_o. Importing this package registers ``webshop``; the engine loads the
catalogue, the goals and the search index when first built.
"""

from __future__ import annotations

from pathlib import Path

from mctsep.core.types import Task
from mctsep.envs.registry import EnvSpec, register
from mctsep.envs.webshop.engine import WebShopEnv
from mctsep.envs.webshop.goals import GOAL_SEED, SHUFFLE_SEED, TASK_TYPES, WebShopTasks
from mctsep.envs.webshop.layout import DOCUMENTS, INSTRUCTIONS, PRODUCTS, data_root
from mctsep.envs.webshop.paper import PAPER_ROWS, PAPER_SPLIT
from mctsep.envs.webshop.products import PRICE_SEED
from mctsep.envs.webshop.prompt import SYSTEM_PROMPT

__all__ = ["TASK_TYPES", "WebShopEnv", "WebShopTasks"]


def slug(task: Task) -> str:
    """``webshop:synthetic/42`` -> ``synthetic-00042`` (sorted file names, no ':')."""
    goal_set, _, index = task.id.removeprefix("webshop:").partition("/")
    return f"{goal_set}-{int(index):05d}" if index.isdigit() else task.id.replace("/", "__")


def data_version(data_path: str | Path | None) -> str:
    """The files' sizes and the seeds: goal texts (their price limits) depend on both."""
    root = data_root(data_path)
    sizes = ", ".join(f"{Path(name).name} ({(root / name).stat().st_size} B)"
                      for name in (PRODUCTS, INSTRUCTIONS, DOCUMENTS))
    return f"{sizes}; seeds: prices {PRICE_SEED}, goals {GOAL_SEED}, shuffle {SHUFFLE_SEED}"


def _start_progress(task: Task) -> float:
    return 0.0  # WebShop pays only at purchase: every first state is worth nothing


register(EnvSpec(
    name="webshop",
    tasks=lambda data_path: WebShopTasks(data_path),
    make=lambda max_steps: WebShopEnv(max_steps=max_steps),
    task_types=TASK_TYPES,
    train_split="train",
    eval_split="test",
    slug=slug,
    published=PAPER_ROWS,
    published_split=PAPER_SPLIT,
    version=data_version,
    start_progress=_start_progress,
    system_prompt=SYSTEM_PROMPT,
    metric="reward",
))
