"""WebShop as the layers above see it: registered, named, prompted and reported as a reward."""

from __future__ import annotations

from pathlib import Path

from mctsep.config import RunConfig
from mctsep.envs import registry
from mctsep.envs.expert_replay import replay_expert
from mctsep.envs.webshop.prompt import SYSTEM_PROMPT
from mctsep.evaluate.episode import Episode
from mctsep.evaluate.tables import comparison_table, markdown_table, summarise
from mctsep.policy.prompts import SYSTEM_PROMPT as PAPER_PROMPT


def test_the_spec_names_splits_types_files_and_version(webshop_data: Path) -> None:
    spec = registry.get("webshop")
    assert (spec.train_split, spec.eval_split, spec.metric) == ("train", "test", "reward")
    assert spec.task_types == ("beauty", "electronics", "fashion", "garden", "grocery")
    tasks = spec.tasks(webshop_data).tasks("test")
    assert registry.slug_of(tasks[7]) == "synthetic-00007"
    assert "seeds: prices 0, goals 0, shuffle 233" in spec.version(webshop_data)
    assert spec.start_progress is not None and spec.start_progress(tasks[0]) == 0.0


def test_the_expert_replays_through_the_free_text_search(webshop_data: Path) -> None:
    spec = registry.get("webshop")
    tasks = spec.tasks(webshop_data).tasks("test")
    # goal 444's product is not among the instruction's 50 results: the expert searches its
    # title, a query env.actions() does not list but the search bar admits
    result = replay_expert(spec.make(15), tasks[444])
    assert result.won and not result.reason and result.final == 1.0


def test_a_webshop_run_config_takes_the_webshop_prompt() -> None:
    assert RunConfig.model_validate({"env": {"name": "webshop"}}).policy.system_prompt == \
        SYSTEM_PROMPT
    assert RunConfig().policy.system_prompt is None  # ALFWorld: the paper's, as before
    mine = RunConfig.model_validate({"env": {"name": "webshop"},
                                     "policy": {"system_prompt": "Shop."}})
    assert mine.policy.system_prompt == "Shop."
    assert SYSTEM_PROMPT != PAPER_PROMPT


def test_the_report_leads_with_the_mean_reward() -> None:
    episodes = [Episode("a", "fashion", True, 4, 1.0), Episode("b", "fashion", False, 15, 0.5),
                Episode("c", "garden", False, 6, 0.0)]
    report = summarise(episodes, {"metric": "reward", "model": "m", "split": "test"},
                       registry.get("webshop").task_types)
    table = markdown_table(report)
    assert "| mean reward x 100 | 50.0 | - | - | 75.0 | 0.0 | - |" in table
    assert "| 95% CI (reward) | 0.0-100.0 | - | - | 26.0-100.0 | 0.0-0.0 | - |" in table
    assert "| success rate | 0.33 | - | - | 0.50 | 0.00 | - |" in table
    assert table.index("mean reward") < table.index("success rate")
    rows = comparison_table(report, "ours", registry.get("webshop").published, "test")
    assert "| ours | m | test (3 tasks) | 1 | ? | reward x 100 | 50.0 | - | - | 75.0 | 0.0 | - |" \
        in rows
    assert ("| MCTS-EP (paper) | Llama-3.1-8B-Instruct | test | 1 | not stated | reward x 100 "
            "| 81.0 | - | - | - | - | - |") in rows
