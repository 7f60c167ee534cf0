"""The report of a synthetic run: sections, numbers, plots, partial runs, errors, the CLI."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from mctsep.cli.report_cmd import report
from mctsep.cli.run_cmd import VS_EXPERT, stage_table
from mctsep.config import ConfigError
from mctsep.envs.alfworld import PAPER_ROWS
from mctsep.reference import FOLDER, LIVE, with_reference_rows
from mctsep.report import build_report
from mctsep.report.build import SECTIONS
from mctsep.report.html import markdown_to_html
from tests.report.runs import (
    REFERENCE,
    eval_report,
    full_run,
    reference_evals,
    shop_report,
    shop_run,
)

PNG = b"\x89PNG\r\n\x1a\n"


def html_of(run: Path) -> str:
    return (run / "report.html").read_text()


def test_report_has_every_section_and_the_run_name(built_run: Path) -> None:
    html = html_of(built_run)
    assert "<title>mctsep report: run</title>" in html
    for section in ("status", "evaluation", "data", "training", "cost", "trees", "config"):
        assert f"<section id=\"{section}\">" in html
    assert "iterations: 3" in html  # config.yaml, verbatim


def test_evaluation_tables_carry_every_stage_and_the_paper_rows(built_run: Path) -> None:
    html = html_of(built_run)
    for stage in ("base", "iter_0 (expert SFT)", "iter_1"):
        assert f"<h3>{stage}</h3>" in html
    # Overall success rates of the three stages (2/18, 9/18, 15/18) and their Wilson intervals.
    for rate in ("0.11", "0.50", "0.83"):
        assert f"<td>{rate}</td>" in html
    ci = eval_report("iter_1")["overall"]["success_ci95"]
    assert f"{ci[0]:.2f}-{ci[1]:.2f}" in html
    for paper in PAPER_ROWS:
        assert paper["method"] in html
    # Our rows are marked, the paper's are not.
    # 3 stages x (success, steps over all tasks, steps over successes)
    assert html.count("<tr class=\"ours\">") == 9
    assert "step cap: 50" in html and "step cap: not stated" in html
    assert "iter_2" not in html.split("<h3>Comparison")[1].split("</table>")[0]  # no eval yet


def test_search_training_and_cost_numbers(built_run: Path) -> None:
    html = html_of(built_run)
    summary = json.loads((built_run / "iter_1/search/summary.json").read_text())
    b, p = sum(t["trajectories"] for t in summary), sum(t["pairs"] for t in summary)
    data = html.split("<section id=\"data\">")[1].split("</section>")[0]
    row = data.split(">iter_1</td>")[1].split("</tr>")[0]
    assert f"<td>{b}</td>" in row and f"<td>{p}</td>" in row
    assert "<td>0.875</td>" in html and "<td>0.550</td>" in html  # preference after / before
    assert "<td>0.182</td>" in html  # last DPO loss of iter_1: 0.69 * exp(-40 / 30)
    secs = sum(t["seconds"] for t in summary) / len(summary)
    assert f"<td>{secs:.1f}</td>" in html


def test_plots_are_pngs_referenced_relatively(built_run: Path) -> None:
    html = html_of(built_run)
    for key in ("eval", "yield", "sft", "dpo", "cost"):
        png = built_run / "plots" / f"{key}.png"
        assert png.read_bytes()[:8] == PNG
        assert f"src=\"plots/{key}.png\"" in html
        assert png.stat().st_mode & 0o044  # readable by others: a report is shared


def test_report_is_offline(built_run: Path) -> None:
    pages = [built_run / "report.html", *sorted((built_run / "trees").glob("*.html"))]
    for path in pages:
        text = path.read_text()
        assert not re.search(r"(src|href)=\"(https?:)?//", text), path
        assert "@import" not in text and "url(http" not in text


def test_tree_index_links_every_tree_page(built_run: Path) -> None:
    html = html_of(built_run)
    for it in ("iter_1", "iter_2"):
        name = f"{it}__fake__door.html"
        assert (built_run / "trees" / name).is_file()
        assert f"href=\"trees/{name}\"" in html


def test_a_partial_run_renders_with_notes(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "iter_0").mkdir(parents=True)
    (run / "config.yaml").write_text("env: alfworld\n")
    html = html_of(build_report(run).parent)
    for skipped in ("success and steps plot skipped", "|B| / |P| plot skipped",
                    "SFT loss plot skipped", "DPO plot skipped", "search cost plot skipped",
                    "No saved trees yet"):
        assert skipped in html
    assert not (run / "plots").exists() or not list((run / "plots").glob("*.png"))


def test_an_eval_only_run_draws_the_eval_plot_only(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "eval_base").mkdir(parents=True)
    (run / "eval_base" / "eval.json").write_text(json.dumps(eval_report("base")))
    html = html_of(build_report(run).parent)
    assert (run / "plots" / "eval.png").is_file()
    assert not (run / "plots" / "dpo.png").exists()
    assert "No config.yaml" in html and "<td>0.11</td>" in html


def test_a_damaged_file_is_named_and_the_rest_still_renders(tmp_path: Path) -> None:
    run = full_run(tmp_path / "run")
    (run / "iter_1" / "eval" / "eval.json").write_text("{\"overall\": ")  # cut short
    (run / "iter_1" / "dpo_log.json").write_text("{\"not\": \"a list\"}")
    (run / "eval_base" / "eval.json").write_text("{\"overall\": {}}")
    html = html_of(build_report(run).parent)
    assert "eval_base/eval.json has no &#x27;overall&#x27; / &#x27;by_type&#x27;" in html
    assert "could not read iter_1/eval/eval.json" in html
    assert "iter_1/dpo_log.json is a JSON dict" in html
    assert "<td>0.50</td>" in html  # iter_0 still reported


@pytest.mark.parametrize("make", ["missing", "empty", "file"])
def test_not_a_run_folder_is_a_one_line_config_error(tmp_path: Path, make: str) -> None:
    path = tmp_path / "x"
    if make == "empty":
        path.mkdir()
    elif make == "file":
        path.write_text("hi")
    with pytest.raises(ConfigError) as info:
        build_report(path)
    message = str(info.value)
    assert str(path) in message and "\n" not in message and "--out" in message


def test_cli_writes_the_report(tmp_path: Path) -> None:
    app = typer.Typer()
    app.command()(report)
    run = full_run(tmp_path / "run")
    result = CliRunner().invoke(app, [str(run)])
    assert result.exit_code == 0, result.output
    assert "report.html" in result.output and (run / "report.html").is_file()
    bad = CliRunner().invoke(app, [str(tmp_path / "nope")])
    assert isinstance(bad.exception, ConfigError)


def test_markdown_to_html_escapes_and_keeps_dash_rows() -> None:
    md = "**T** <x>\n\n| a | b |\n|---|---|\n| - | - |\n| <b> | 1 |\n"
    out = markdown_to_html(md)
    assert "<strong>T</strong> &lt;x&gt;" in out
    assert out.count("<tr>") == 3  # header + the all-dash row + one more
    assert "&lt;b&gt;" in out


# --- the evaluation after SFT on B (w/o DPO) and reward-metric environments --------------------


def section(html: str, key: str) -> str:
    return html.split(f"<section id=\"{key}\">")[1].split("</section>")[0]


def row_names(html: str) -> list[str]:
    """The first cell of every row of the first table in ``html``."""
    body = html.split("<tbody>")[1].split("</tbody>")[0]
    rows = re.findall(r"<tr[^>]*>(.*?)</tr>", body, re.S)
    return [re.sub(r"<.*?>", "", row.split("</td>")[0]) for row in rows]


def test_the_eval_after_sft_on_b_is_reported_before_the_iterations_final_eval(
    tmp_path: Path,
) -> None:
    html = html_of(build_report(full_run(tmp_path / "run", eval_sft=True)).parent)
    evaluation = section(html, "evaluation")
    stages = re.findall(r"<h3>(.*?)</h3>", evaluation)
    assert stages[:4] == ["base", "iter_0 (expert SFT)", "iter_1 after SFT on B (w/o DPO)",
                          "iter_1"]
    sft_table = evaluation.split("<h3>iter_1 after SFT on B (w/o DPO)</h3>")[1].split("<h3>")[0]
    assert "<td>0.67</td>" in sft_table  # 12/18, its own numbers, not iter_1's 0.83
    comparison = evaluation.split("<h3>Comparison")[1]
    assert comparison.index("mctsep iter_1 after SFT on B (w/o DPO)") < comparison.index(
        "mctsep iter_1</strong>")
    assert comparison.count("<tr class=\"ours\">") == 12  # 4 stages x 3 rows
    status = row_names(section(html, "status"))
    assert status == ["base", "iter_0 (expert SFT)", "iter_1 after SFT on B (w/o DPO)",
                      "iter_1", "iter_2"]


@pytest.fixture(scope="module")
def shop_html(tmp_path_factory: pytest.TempPathFactory) -> str:
    root = shop_run(tmp_path_factory.mktemp("shop") / "run")
    return html_of(build_report(root).parent)


def test_a_reward_run_leads_with_reward_x_100_and_its_interval(shop_html: str) -> None:
    evaluation = section(shop_html, "evaluation")
    final = evaluation.split("<h3>iter_1</h3>")[1].split("<h3>")[0]
    assert row_names(final)[:4] == ["tasks", "mean reward x 100", "95% CI (reward)",
                                    "success rate"]
    overall = shop_report("iter_1")["overall"]
    lo, hi = overall["progress_ci95"]
    assert f"<td>{100 * overall['mean_progress']:.1f}</td>" in final  # 78.0
    assert f"<td>{100 * lo:.1f}-{100 * hi:.1f}</td>" in final
    assert "<td>0.60</td>" in final  # success beside it
    sft = evaluation.split("<h3>iter_1 after SFT on B (w/o DPO)</h3>")[1].split("<h3>")[0]
    assert f"<td>{100 * shop_report('iter_1_sft')['overall']['mean_progress']:.1f}</td>" in sft
    comparison = evaluation.split("<h3>Comparison")[1]
    ours = comparison[comparison.index("mctsep iter_1</strong>"):]
    assert ours.index(">reward x 100</td>") < ours.index(">success</td>")
    assert "MCTS-EP w/o DPO (paper)" in comparison and "<td>68.0</td>" in comparison
    assert "normal 95% interval of the mean reward" in evaluation
    assert "Paper rows: test (200 episodes" in comparison


def test_a_reward_run_written_before_meta_named_the_metric_still_leads_with_reward(
    tmp_path: Path,
) -> None:
    html = html_of(build_report(shop_run(tmp_path / "run", metric=None)).parent)
    final = section(html, "evaluation").split("<h3>iter_1</h3>")[1].split("<h3>")[0]
    assert row_names(final)[1:3] == ["mean reward x 100", "95% CI (reward)"]


def test_an_alfworld_run_shows_no_reward(built_run: Path) -> None:
    evaluation = section(html_of(built_run), "evaluation")
    assert "reward" not in evaluation
    final = evaluation.split("<h3>iter_1</h3>")[1].split("<h3>")[0]
    assert row_names(final) == ["tasks", "success rate", "95% CI", "steps (all tasks)",
                                "steps (successes)"]
    assert "Error bars: Wilson 95% interval of the success rate." in evaluation
    assert "after SFT on B" not in html_of(built_run)  # no eval_sft/: no such stage


def test_the_w_o_b_ablation_is_reported_next_to_w_o_dpo(tmp_path: Path) -> None:
    html = html_of(build_report(full_run(tmp_path / "run", eval_sft=True,
                                         without_b=True)).parent)
    evaluation = section(html, "evaluation")
    label = "iter_1 after DPO on P only (w/o B)"
    stages = re.findall(r"<h3>(.*?)</h3>", evaluation)
    assert stages[:5] == ["base", "iter_0 (expert SFT)", label,
                          "iter_1 after SFT on B (w/o DPO)", "iter_1"]
    own = evaluation.split(f"<h3>{label}</h3>")[1].split("<h3>")[0]
    assert "<td>0.61</td>" in own  # 11/18, its own numbers
    comparison = evaluation.split("<h3>Comparison")[1]
    assert comparison.index(f"mctsep {label}") < comparison.index(
        "mctsep iter_1 after SFT on B (w/o DPO)")
    assert comparison.count("<tr class=\"ours\">") == 15  # 5 stages x 3 rows
    status = section(html, "status")
    assert row_names(status) == ["base", "iter_0 (expert SFT)", label,
                                 "iter_1 after SFT on B (w/o DPO)", "iter_1", "iter_2"]
    ablation_row = re.findall(r"<tr[^>]*>(.*?)</tr>", status, re.S)[3]  # header row first
    cells = re.findall(r"<td[^>]*>(.*?)</td>", ablation_row, re.S)
    # eval.json, no search, no SFT log, its own DPO log and preference.json, no trees
    assert [re.sub(r"<.*?>", "", c) for c in cells[1:]] == ["yes", "-", "-", "yes", "yes", "-"]
    training = section(html, "training")
    named = r"<td[^>]*>w/o B \(from iter_0\)</td>"
    assert len(re.findall(named, training)) == 2  # last logged values, held-out accuracy
    prefs = training.split("Held-out preference accuracy")[1]
    ablation_pref = re.split(named, prefs)[1].split("</tr>")[0]
    cells = re.findall(r"<td[^>]*>(.*?)</td>", ablation_pref)
    assert cells[:4] == ["40", "16", "0.500", "0.750"]
    # the pi_ref its margins are measured against; iteration 1's file predates the field: base
    assert cells[-1] == "start adapter"
    iteration_1 = re.split(r"<td[^>]*>iter_1</td>", prefs)[1].split("</tr>")[0]
    assert re.findall(r"<td[^>]*>(.*?)</td>", iteration_1)[-1] == "base model"


def test_a_run_without_the_ablation_names_no_w_o_b(built_run: Path) -> None:
    assert "w/o B" not in html_of(built_run)


# --- a demo's reference runs (<run>/reference/<slug>/), beside its own stages -----------------


def table_of(html: str) -> tuple[list[str], list[list[str]]]:
    """The header and the rows' cell texts of the first table in ``html``."""
    head = re.findall(r"<th(?: [^>]*)?>(.*?)</th>", html.split("</thead>")[0])
    body = html.split("<tbody>")[1].split("</tbody>")[0]
    rows = re.findall(r"<tr[^>]*>(.*?)</tr>", body, re.S)
    return head, [[re.sub(r"<.*?>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", r, re.S)]
                  for r in rows]


def beside(evaluation: str) -> str:
    """The table of the demo beside its reference runs, in the evaluation section's html."""
    return evaluation.split("<h3>This demo beside the reference")[1].split("<h3>")[0]


@pytest.mark.parametrize("shop", [False, True], ids=["alfworld", "webshop"])
def test_reference_rows_are_the_demos_printed_table(tmp_path: Path, shop: bool) -> None:
    """The report's rows are the rows `mctsep demo` printed, labels and cells: the table drawn
    by the demo's own code (run_cmd.stage_table, reference.with_reference_rows)."""
    root = (shop_run if shop else full_run)(tmp_path / "run")
    folder = reference_evals(root, shop=shop)
    label = f"reference run (results/{REFERENCE})"
    head, rows = table_of(beside(section(html_of(build_report(root).parent), "evaluation")))
    printed = with_reference_rows(stage_table(root), (label, stage_table(folder)))
    cells = {str(c.header): [str(v) for v in c.cells] for c in printed.columns}
    # the search's columns and the paired one are the report's other sections' business
    assert head == [h for h in cells if h not in ("|B|", "|P|", "held-out pref. acc.", VS_EXPERT)]
    assert rows == [[cells[h][r] for h in head] for r in range(printed.row_count)]
    own = ["base model", "after expert SFT",
           *(["after SFT on B, iteration 1 (w/o DPO)"] if shop else []),  # shop_run's eval_sft
           "after MCTS-EP iteration 1"]
    assert [r[0] for r in rows] == [*(f"{LIVE}: {s}" for s in own),
                                    f"{label}: after expert SFT",
                                    f"{label}: after MCTS-EP iteration 3"]
    assert ("reward x 100" in head) is shop


def test_reference_stages_follow_the_runs_own_in_every_evaluation_table(tmp_path: Path) -> None:
    root = full_run(tmp_path / "run")
    reference_evals(root)
    label = f"reference run (results/{REFERENCE})"
    evaluation = section(html_of(build_report(root).parent), "evaluation")
    stages = re.findall(r"<h3>(.*?)</h3>", evaluation)
    assert stages == ["This demo beside the reference run", "base", "iter_0 (expert SFT)",
                      "iter_1", f"{label}: after expert SFT", f"{label}: after MCTS-EP iteration 3",
                      "Comparison with the paper (Tables 1-2)"]
    final = evaluation.split(f"<h3>{label}: after MCTS-EP iteration 3</h3>")[1].split("<h3>")[0]
    assert "<td>0.94</td>" in final  # 17/18: the reference's own numbers
    assert f"{FOLDER}/{REFERENCE}/" in beside(evaluation)  # where its files are
    comparison = evaluation.split("<h3>Comparison")[1]
    assert comparison.index("mctsep iter_1</strong>") < comparison.index(
        f"{label}: after expert SFT</strong>") < comparison.index(
        f"{label}: after MCTS-EP iteration 3</strong>") < comparison.index(
        PAPER_ROWS[0]["method"])
    assert comparison.count("<tr class=\"ours\">") == 15  # (3 own + 2 reference stages) x 3
    # what the report shows only of this run's own (the plot, the other sections) is unchanged
    assert "reference run" not in html_of(root).split("<section id=\"evaluation\">")[0]
    assert "reference run" not in html_of(root).split("<section id=\"data\">")[1]


def normalised(html: str) -> str:
    return re.sub(r"generated \d{4}-\d\d-\d\d \d\d:\d\d UTC", "generated -", html)


def test_a_run_without_reference_rows_reports_as_before(tmp_path: Path, built_run: Path) -> None:
    """No reference/ (a training run's, a demo's without one), or one with nothing evaluated
    yet: the report is the one drawn before the demo evaluated references."""
    html = html_of(built_run)
    assert "reference run" not in html and f"{LIVE}:" not in html and "beside" not in html
    root = full_run(tmp_path / "run")
    before = normalised(html_of(build_report(root).parent))
    (root / FOLDER / "stopped" / "iter_0" / "adapter").mkdir(parents=True)  # unpacked only
    (root / FOLDER / "empty").mkdir()
    assert normalised(html_of(build_report(root).parent)) == before
    reference_evals(root)  # and once evaluated, only the evaluation section changes
    after = normalised(html_of(build_report(root).parent))
    for key, _ in SECTIONS:
        if key != "evaluation":
            assert section(after, key) == section(before, key), key
    for stage in ("base", "iter_0 (expert SFT)", "iter_1"):
        table = f"<h3>{stage}</h3>"
        assert section(after, "evaluation").split(table)[1].split("<h3>")[0] == \
            section(before, "evaluation").split(table)[1].split("<h3>")[0]
