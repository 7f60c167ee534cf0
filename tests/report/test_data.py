"""Reading a run: the stage after SFT on B (w/o DPO) in its place, and each stage's headline."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.core.atomic import write_json
from mctsep.evaluate.tables import metric_of
from mctsep.reference import FOLDER
from mctsep.report.data import load_run
from tests.report.runs import (
    REFERENCE,
    eval_report,
    full_run,
    reference_evals,
    shop_report,
    shop_run,
)

SFT_LABEL = "iter_1 after SFT on B (w/o DPO)"


def test_the_eval_after_sft_on_b_is_a_stage_before_the_iterations_final_one(
    tmp_path: Path,
) -> None:
    run = load_run(full_run(tmp_path / "run", eval_sft=True))
    assert [s.name for s in run.stages] == ["base", "iter_0", "iter_1_sft", "iter_1", "iter_2"]
    sft = run.stages[2]
    assert sft.label == SFT_LABEL and sft.before_dpo and sft.iteration == 1
    assert sft.eval_path == tmp_path / "run/iter_1/eval_sft/eval.json"
    assert sft.report is not None and sft.report["overall"]["successes"] == 12
    final = run.stages[3]
    assert not final.before_dpo and final.report["overall"]["successes"] == 15  # type: ignore[index]


def test_without_the_file_there_is_no_such_stage(tmp_path: Path) -> None:
    run = load_run(full_run(tmp_path / "run"))
    assert [s.name for s in run.stages] == ["base", "iter_0", "iter_1", "iter_2"]
    assert not any(s.before_dpo for s in run.stages)


def test_a_damaged_eval_after_sft_is_a_problem_line_not_an_exception(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run", eval_sft=True)
    (root / "iter_1/eval_sft/eval.json").write_text("[1, 2]")
    run = load_run(root)
    sft = next(s for s in run.stages if s.before_dpo)
    assert sft.report is None
    assert run.problems == ["iter_1/eval_sft/eval.json is a JSON list, expected a dict: ignored"]


@pytest.mark.parametrize(("config", "metric", "expected"), [
    ("env: alfworld\n", "reward", "reward"),  # the file's own meta wins
    ("env:\n  name: webshop\n", "success", "success"),
    ("env:\n  name: webshop\n", None, "reward"),  # older file: the environment's headline
    ("env: alfworld\n", None, "success"),
    ("env: no_such_env\n", None, "success"),
    (None, None, "success"),
])
def test_the_headline_comes_from_meta_then_the_environment_then_success(
    tmp_path: Path, config: str | None, metric: str | None, expected: str
) -> None:
    root = tmp_path / "run"
    (root / "eval_base").mkdir(parents=True)
    if config is not None:
        (root / "config.yaml").write_text(config)
    (root / "eval_base/eval.json").write_text(json.dumps(shop_report("base", metric)))
    run = load_run(root)
    assert run.stages[0].metric == expected and run.metric == expected
    # evaluate/tables.py reads the headline from meta: the fallback is written there
    assert metric_of(run.stages[0].report) == expected  # type: ignore[arg-type]


def test_a_webshop_run_leads_with_the_reward(tmp_path: Path) -> None:
    run = load_run(shop_run(tmp_path / "run"))
    assert run.metric == "reward"
    assert [s.label for s in run.stages] == ["base", "iter_0 (expert SFT)", SFT_LABEL, "iter_1"]


def test_an_alfworld_run_leads_with_success(tmp_path: Path) -> None:
    run = load_run(full_run(tmp_path / "run", eval_sft=True))
    assert run.metric == "success"
    assert all(s.metric == "success" for s in run.stages)
    assert run.stages[0].report == eval_report("base")  # read as written: no metric added


WITHOUT_B_LABEL = "iter_1 after DPO on P only (w/o B)"


def test_the_without_b_ablation_is_a_stage_just_before_iteration_1s_w_o_dpo(
    tmp_path: Path,
) -> None:
    run = load_run(full_run(tmp_path / "run", eval_sft=True, without_b=True))
    assert [s.name for s in run.stages] == ["base", "iter_0", "without_b", "iter_1_sft",
                                            "iter_1", "iter_2"]  # the paper's ablation order
    ablation = run.stages[2]
    assert ablation.label == WITHOUT_B_LABEL and ablation.without_b and ablation.iteration == 1
    assert not ablation.before_dpo
    assert ablation.eval_path == tmp_path / "run/ablation/without_b/eval/eval.json"
    assert ablation.report is not None and ablation.report["overall"]["successes"] == 11
    assert run.without_b is not None and run.without_b.dpo_log
    assert run.without_b.preference["after"]["accuracy"] == 0.75  # type: ignore[index]
    without_dpo = run.stages[3]
    assert not without_dpo.without_b and without_dpo.label == SFT_LABEL


def test_without_the_ablation_folder_there_is_no_w_o_b_stage(tmp_path: Path) -> None:
    run = load_run(full_run(tmp_path / "run", eval_sft=True))
    assert run.without_b is None and not any(s.without_b for s in run.stages)


def test_a_damaged_w_o_b_file_is_a_problem_line_not_an_exception(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run", without_b=True)
    (root / "ablation/without_b/preference.json").write_text("[1]")
    run = load_run(root)
    assert run.without_b is not None and run.without_b.preference is None
    assert run.problems == [
        "ablation/without_b/preference.json is a JSON list, expected a dict: ignored"]
    assert next(s for s in run.stages if s.without_b).report is not None


# --- the reference runs a demo evaluated beside its own stages (<run>/reference/<slug>/) -------


def test_a_demos_reference_runs_are_read_with_the_labels_its_table_gave_them(
    tmp_path: Path,
) -> None:
    root = full_run(tmp_path / "run")
    elsewhere = "reference run (/data/x-reference, trained on generated games)"  # --reference
    reference_evals(root, "x-reference", label=elsewhere)
    reference_evals(root)
    (root / FOLDER / "stopped").mkdir()  # the demo was stopped before unpacking anything
    (root / FOLDER / ".y.pending").mkdir()
    run = load_run(root)
    assert [s.name for s in run.stages] == ["base", "iter_0", "iter_1", "iter_2"]  # its own
    assert [r.folder for r in run.references] == [f"{FOLDER}/{REFERENCE}",
                                                  f"{FOLDER}/x-reference"]
    committed, found = run.references
    assert committed.label == f"reference run (results/{REFERENCE})"
    assert found.label == elsewhere  # as its eval.json files recorded it, verbatim
    assert [(s.name, s.summary) for s in committed.run.evaluated()] == [
        ("iter_0", "after expert SFT"), ("iter_3", "after MCTS-EP iteration 3")]
    assert committed.run.evaluated()[1].report["overall"]["successes"] == 17  # type: ignore[index]
    assert run.problems == []


def test_a_run_without_a_reference_folder_has_no_references(tmp_path: Path) -> None:
    assert load_run(full_run(tmp_path / "run")).references == []


def test_a_damaged_reference_eval_is_a_problem_line_of_the_demos(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run")
    (reference_evals(root) / "iter_3/eval/eval.json").write_text("{\"overall\": ")
    run = load_run(root)
    assert len(run.problems) == 1
    assert run.problems[0].startswith(f"{FOLDER}/{REFERENCE}: could not read "
                                      "iter_3/eval/eval.json: ")
    (ref,) = run.references
    assert ref.label == f"reference run (results/{REFERENCE})"  # from iter_0's file
    assert [s.name for s in ref.run.evaluated()] == ["iter_0"]


def test_under_carry_after_sft_on_b_iteration_2s_stages_say_where_they_started(
    tmp_path: Path,
) -> None:
    """With ``loop.carry: after_sft_on_b`` iteration 2 starts from iteration 1's SFT on B, not
    its DPO: its rows say so, iteration 1's (and every row of a default run) do not."""
    root = full_run(tmp_path / "run", eval_sft=True)
    # iteration 2 evaluated before and after its DPO
    write_json(root / "iter_2/eval_sft/eval.json", eval_report("iter_1_sft"))
    write_json(root / "iter_2/eval/eval.json", eval_report("iter_1"))
    default = {s.name: (s.label, s.summary) for s in load_run(root).stages}
    config = root / "config.yaml"
    config.write_text(config.read_text() + "loop:\n  carry: after_sft_on_b\n")
    carried = {s.name: (s.label, s.summary) for s in load_run(root).stages}
    assert carried["iter_2"] == ("iter_2 (from iter_1 after SFT on B)",
                                 "after MCTS-EP iteration 2, from iteration 1's SFT on B")
    assert carried["iter_2_sft"] == (
        "iter_2 after SFT on B (w/o DPO) (from iter_1 after SFT on B)",
        "after SFT on B, iteration 2 (w/o DPO), from iteration 1's SFT on B")
    assert default["iter_2"] == ("iter_2", "after MCTS-EP iteration 2")
    assert {k: v for k, v in carried.items() if not k.startswith("iter_2")} == \
        {k: v for k, v in default.items() if not k.startswith("iter_2")}
