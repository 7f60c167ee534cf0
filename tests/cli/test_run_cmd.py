"""The table `mctsep run` ends with: every stage, w/o DPO included; reward first on WebShop."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from rich.table import Table

from mctsep.cli.app import main
from mctsep.cli.run_cmd import stage_table, timings_table
from mctsep.core.layout import RunLayout
from mctsep.evaluate.paired import compare
from mctsep.pipeline import add_time
from tests.report.runs import full_run, reference_evals, shop_report, shop_run

ALFWORLD_COLUMNS = ["stage", "tasks", "success", "95% CI", "steps (all)", "steps (won)",
                    "vs expert SFT (paired 95%)", "|B|", "|P|", "held-out pref. acc."]


def rows(table: Table) -> list[dict[str, str]]:
    """The table's rows as {column header: cell}."""
    columns = [(str(c.header), [str(v) for v in c.cells]) for c in table.columns]
    return [{h: cells[i] for h, cells in columns} for i in range(table.row_count)]


def test_an_alfworld_run_keeps_its_columns_and_rows(tmp_path: Path) -> None:
    table = stage_table(full_run(tmp_path / "run"))
    assert [str(c.header) for c in table.columns] == ALFWORLD_COLUMNS
    got = rows(table)
    assert [r["stage"] for r in got] == ["base model", "after expert SFT",
                                         "after MCTS-EP iteration 1"]  # iter_2: no eval yet
    assert [r["success"] for r in got] == ["0.11", "0.50", "0.83"]
    assert got[2]["held-out pref. acc."] == "0.55 -> 0.88"
    assert got[2]["|B|"] != "-" and got[1]["|B|"] == "-"
    assert {r["vs expert SFT (paired 95%)"] for r in got} == {"-"}  # no episode files here


def test_the_eval_after_sft_on_b_is_a_row_before_the_iterations_final_one(
    tmp_path: Path,
) -> None:
    got = rows(stage_table(full_run(tmp_path / "run", eval_sft=True)))
    assert [r["stage"] for r in got] == ["base model", "after expert SFT",
                                         "after SFT on B, iteration 1 (w/o DPO)",
                                         "after MCTS-EP iteration 1"]
    sft, final = got[2], got[3]
    assert sft["success"] == "0.67" and final["success"] == "0.83"
    # SFT on B has trained on B; P and its preference accuracy belong to the end, after DPO
    assert sft["|B|"] == final["|B|"] != "-"
    assert (sft["|P|"], sft["held-out pref. acc."]) == ("-", "-")
    assert final["|P|"] != "-"


def test_a_reward_run_leads_with_reward_x_100_and_its_interval(tmp_path: Path) -> None:
    table = stage_table(shop_run(tmp_path / "run"))
    assert [str(c.header) for c in table.columns][:6] == [
        "stage", "tasks", "reward x 100", "95% CI (reward)", "success", "95% CI"]
    got = rows(table)
    assert [r["stage"] for r in got][2] == "after SFT on B, iteration 1 (w/o DPO)"
    for row, stage in zip(got, ("base", "iter_0", "iter_1_sft", "iter_1"), strict=True):
        overall = shop_report(stage)["overall"]
        lo, hi = overall["progress_ci95"]
        assert row["reward x 100"] == f"{100 * overall['mean_progress']:.1f}"
        assert row["95% CI (reward)"] == f"{100 * lo:.1f}-{100 * hi:.1f}"
        assert row["success"] == f"{overall['success_rate']:.2f}"
    assert got[3]["reward x 100"] == "78.0" and got[3]["held-out pref. acc."] == "0.50 -> 0.75"
    # each stage against the expert-SFT one, goal by goal, from the episode files
    versus = [r["vs expert SFT (paired 95%)"] for r in got]
    assert versus[1] == "-" and versus[0].startswith("-") and versus[3].startswith("+")
    d = compare(RunLayout(tmp_path / "run").eval(0), RunLayout(tmp_path / "run").eval(1))
    assert versus[3] == f"{d.differences[0].diff:+.1f} ({d.differences[0].low:+.1f} to " \
        f"{d.differences[0].high:+.1f})"
    assert d.differences[0].measure == "reward x 100"


def test_a_damaged_eval_leaves_its_row_out(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run", eval_sft=True)
    (root / "iter_1/eval_sft/eval.json").write_text("{\"overall\": ")  # cut short
    got = rows(stage_table(root))
    assert [r["stage"] for r in got] == ["base model", "after expert SFT",
                                         "after MCTS-EP iteration 1"]


def test_wall_times_add_up_over_resumed_attempts_and_print_in_order(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = full_run(tmp_path / "run")
    layout = RunLayout(root)
    add_time(layout, "expert SFT", 90.0)
    add_time(layout, "iteration 1: search", 600.0)
    add_time(layout, "expert SFT", 30.0)  # the stage resumed after a kill
    assert json.loads(layout.timings.read_text()) == {"expert SFT": 120.0,
                                                      "iteration 1: search": 600.0}
    assert rows(timings_table(root)) == [{"stage": "expert SFT", "minutes": "2.0"},
                                         {"stage": "iteration 1: search", "minutes": "10.0"}]
    layout.timings.write_text("{not json")
    add_time(layout, "eval: base model", 6.0)  # a damaged record is started over, not fatal
    assert json.loads(layout.timings.read_text()) == {"eval: base model": 6.0}
    assert main(["report", str(root), "--tables"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"\| after MCTS-EP iteration 1 +\|", out)  # markdown: piped, not a tty
    assert re.search(r"\| eval: base model +\| +0\.1 \|", out)


def test_the_w_o_b_ablation_is_a_row_beside_w_o_dpo_with_its_own_p_accuracy(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = full_run(tmp_path / "run", eval_sft=True, without_b=True)
    got = rows(stage_table(root))
    assert [r["stage"] for r in got] == ["base model", "after expert SFT",
                                         "after DPO on P only, iteration 1 (w/o B)",
                                         "after SFT on B, iteration 1 (w/o DPO)",
                                         "after MCTS-EP iteration 1"]
    without_b, final = got[2], got[4]
    assert without_b["success"] == "0.61"  # 11/18: its own eval, not iteration 1's
    # trained on iteration 1's P and no B; its held-out accuracy from ablation/without_b/
    assert (without_b["|B|"], without_b["|P|"]) == ("-", final["|P|"])
    assert without_b["held-out pref. acc."] == "0.50 -> 0.75"
    assert final["held-out pref. acc."] == "0.55 -> 0.88"  # iteration 1's own, unchanged
    assert main(["report", str(root), "--tables"]) == 0
    out = capsys.readouterr().out
    assert out.index("(w/o B)") < out.index("(w/o DPO)") < out.index("after MCTS-EP iteration 1")
    assert re.search(r"\| after DPO on P only, iteration 1 \(w/o B\) +\| +18 +\| +0\.61 \|", out)


def test_without_the_ablations_files_there_is_no_w_o_b_row(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run", eval_sft=True, without_b=True)
    (root / "ablation/without_b/eval/eval.json").unlink()  # trained, not evaluated yet
    assert not any("w/o B" in r["stage"] for r in rows(stage_table(root)))


def test_tables_of_a_demo_print_the_reference_runs_rows_as_the_demo_did(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = full_run(tmp_path / "demo")
    reference_evals(root, slug="2026-12-20-alfworld-reference")
    assert main(["report", str(root), "--tables"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"\| this demo: after MCTS-EP iteration 1 +\|", out)
    reference = "reference run (results/2026-12-20-alfworld-reference)"
    assert out.index("this demo: base model") < out.index(f"{reference}: after expert SFT")


def test_tables_of_an_archive_are_the_run_folders_and_nothing_is_written_into_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mctsep.archive import pack

    root = shop_run(tmp_path / "run")
    add_time(RunLayout(root), "iteration 1: search", 600.0)
    assert main(["report", str(root), "--tables"]) == 0
    folder = capsys.readouterr().out
    archive = tmp_path / "results" / "run"
    pack(root, archive)
    before = sorted(p.relative_to(archive) for p in archive.rglob("*"))
    assert main(["report", str(archive), "--tables"]) == 0
    printed = capsys.readouterr().out
    assert f"archived run ({archive})" in printed
    body = lambda out: out[out.index("| stage"):]  # noqa: E731  (the tables, below the title)
    assert body(printed) == body(folder)  # the same rows, read from the gzipped files
    assert sorted(p.relative_to(archive) for p in archive.rglob("*")) == before
    assert main(["report", str(archive)]) == 2  # the HTML report needs a folder to write into
    assert "is an archive: unpack it first" in " ".join(capsys.readouterr().err.split())
