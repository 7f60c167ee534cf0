"""mctsep.reference and `mctsep demo`'s reference rows: a committed reference run is found, its
two adapters unpacked into the demo's folder and evaluated on the demo's tasks, each row
labelled with where it came from; a reference that does not fit is left out with one line, and
without one the demo prints what it printed before."""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Sequence
from html import escape
from pathlib import Path

import pytest
import torch
from rich.table import Table
from safetensors.torch import save_file

from mctsep import reference as reference_module
from mctsep.archive import ADAPTER_FILE, ArchiveError, pack
from mctsep.cli import run_cmd
from mctsep.cli.app import main
from mctsep.cli.run_cmd import stage_table
from mctsep.config import EnvConfig, LoopConfig, PolicyConfig, RunConfig, demo_config
from mctsep.core.atomic import write_json
from mctsep.core.layout import RunLayout
from mctsep.core.state import State
from mctsep.pipeline import Pipeline, save_config
from mctsep.reference import (
    LIVE,
    Adapted,
    archive_of,
    evaluate_reference,
    final_adapter,
    label_of,
    plan_reference,
    recorded_label,
    row_label,
    search_roots,
    stage_name,
    with_reference_rows,
)
from mctsep.report import build_report
from mctsep.report.data import load_run
from tests.report.runs import full_run
from tests.train.conftest import tiny_config

DATE = "2026-12-20"
GENERATED = f"results/{DATE}-generated-reference"


class First:
    """A policy that plays the first admissible command: evaluation without a model."""

    def act(self, state: State, candidates: Sequence[str]) -> str:
        return candidates[0]


class Asked:
    """A policy factory that records which adapter each evaluation asked for."""

    def __init__(self) -> None:
        self.adapters: list[Path | None] = []

    def __call__(self, adapter: Path | None) -> First:
        self.adapters.append(adapter)
        return First()


def tiny(base_model: Path | str | None, **loop: object) -> RunConfig:
    """A run on generated games that takes seconds: 2 walkthroughs, 1 SFT step, 2 eval tasks."""
    settings = {"iterations": 0, "eval_base": False, "expert_split": "train", "expert_tasks": 2,
                "eval_split": "test", "eval_limit": 2, **loop}
    return RunConfig(
        env=EnvConfig(name="generated", max_steps=3),
        policy=PolicyConfig(model=None if base_model is None else str(base_model)),
        train=tiny_config(max_steps=1, batch_size=2, max_length=512, adapter_dtype="float16"),
        loop=LoopConfig(**settings),
    )


def table_rows(table: Table) -> list[dict[str, str]]:
    columns = [(str(c.header), [str(v) for v in c.cells]) for c in table.columns]
    return [{h: cells[i] for h, cells in columns} for i in range(table.row_count)]


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory, base_model: Path) -> Path:
    """A repository with one committed reference run on generated games, packed as the
    pipeline packs: a tiny run's real expert-SFT adapter (iter_0), the same adapter standing in
    for iteration 1's DPO (iter_1), and an iteration 2 under way (searched, no adapter yet)."""
    root = tmp_path_factory.mktemp("repo")
    run = root / "runs" / "reference"
    Pipeline(tiny(base_model), run, say=lambda _m: None, policy_factory=lambda _a: First()).run()
    layout = RunLayout(run)
    shutil.copytree(layout.adapter(0), layout.adapter(1))
    write_json(layout.search(2) / "summary.json", [])
    pack(run, root / GENERATED / "run")
    return root


def fake_archive(root: Path, folder: str, cfg: RunConfig, base: str,
                 iterations: Sequence[int] = (0, 2), sft: Sequence[int] = (),
                 archive: str = "run") -> Path:
    """A reference archive without training: ``cfg`` as its config.yaml and small adapter files
    whose adapter_config.json names ``base`` as their base model: the final adapters of
    ``iterations``, the SFT-on-B ones of ``sft``; packed into results/<folder>/<archive>."""
    run = root / "runs" / folder / archive
    layout = RunLayout(run)
    save_config(cfg, layout)
    for adapter in (*map(layout.adapter, iterations), *map(layout.adapter_sft, sft)):
        adapter.mkdir(parents=True)
        save_file({"a.lora_A.weight": torch.zeros(2, 4, dtype=torch.float16)},
                  str(adapter / ADAPTER_FILE))
        write_json(adapter / "adapter_config.json", {"base_model_name_or_path": base, "r": 2})
    dest = root / "results" / folder / archive
    pack(run, dest)
    return dest


def test_the_demo_finds_unpacks_evaluates_and_labels_the_reference(
    repo: Path, base_model: Path, tmp_path: Path
) -> None:
    cfg, said = tiny(base_model), []
    ref = plan_reference(cfg, say=said.append, roots=[repo])
    assert ref is not None and ref.name == GENERATED
    assert ref.iterations == (0, 1)  # the last iteration with an adapter; iteration 2 has none
    assert ref.label == f"reference run ({GENERATED})"  # trained on the demo's own games
    assert said == [f"{ref.label}: its adapters after expert SFT and after MCTS-EP iteration 1 "
                    "are evaluated on the same tasks after this demo's own stages"]

    demo = full_run(tmp_path / "demo")  # the demo's own stages, evaluated
    asked = Asked()
    pipeline = Pipeline(cfg, demo, say=said.append, policy_factory=asked)
    folder = evaluate_reference(pipeline, ref)
    assert folder == demo / "reference" / f"{DATE}-generated-reference"
    layout, archive = RunLayout(folder), repo / GENERATED / "run"
    assert asked.adapters == [layout.adapter(0), layout.adapter(1)]  # the demo's own evaluate
    for i, stage in ((0, "after expert SFT"), (1, "after MCTS-EP iteration 1")):
        # stored in 16 bits when trained, so unpacked bit for bit
        assert (layout.adapter(i) / ADAPTER_FILE).read_bytes() == \
            (archive / f"iter_{i}" / "adapter" / ADAPTER_FILE).read_bytes()
        report = json.loads((layout.eval(i) / "eval.json").read_text())
        assert report["meta"]["stage"] == f"{ref.label}: {stage}"
        assert report["meta"]["adapter"] == str(layout.adapter(i))
        assert report["overall"]["tasks"] == 2  # the demo's eval tasks
    # just the two adapters and the config (no trees or rows of the reference), nothing
    # half-written
    parts = {p.relative_to(folder).parts[:2] for p in folder.rglob("*") if p.is_file()}
    assert parts == {("config.yaml",), ("iter_0", "adapter"), ("iter_0", "eval"),
                     ("iter_1", "adapter"), ("iter_1", "eval")}
    assert not [p for p in folder.rglob("*") if p.name.startswith(".")]
    timings = json.loads(RunLayout(demo).timings.read_text())
    assert f"eval: {ref.label}: after expert SFT" in timings

    evaluate_reference(pipeline, ref)  # the demo resumed: finished evaluations are skipped
    assert len(asked.adapters) == 2

    got = table_rows(with_reference_rows(stage_table(demo), (ref.label, stage_table(folder))))
    assert [r["stage"] for r in got] == [
        f"{LIVE}: base model", f"{LIVE}: after expert SFT", f"{LIVE}: after MCTS-EP iteration 1",
        f"{ref.label}: after expert SFT", f"{ref.label}: after MCTS-EP iteration 1"]
    assert got[2]["success"] == "0.83"  # the demo's own cells unchanged
    assert got[3]["tasks"] == "2" and got[4]["|B|"] == "-"  # searched by the reference, not here

    # the report, drawn from the folder alone, names the rows as the printed table did
    assert [r.label for r in load_run(demo).references] == [ref.label]
    html = build_report(demo).read_text()
    for row in got:
        assert f">{escape(row['stage'])}</td>" in html


def test_a_reference_carried_from_sft_on_b_is_named_so_in_its_evaluations(
    base_model: Path, tmp_path: Path
) -> None:
    """A reference run with ``loop.carry: after_sft_on_b``: its last iteration started from the
    one before's SFT on B, and the eval.json the demo writes for it (meta.stage) says so."""
    carried = RunConfig(env=EnvConfig(name="generated"), loop=LoopConfig(carry="after_sft_on_b"))
    fake_archive(tmp_path, f"{DATE}-generated-reference", carried, str(base_model))
    cfg = tiny(base_model)
    ref = plan_reference(cfg, say=lambda _m: None, roots=[tmp_path])
    assert ref is not None and ref.carried_sft and ref.iterations == (0, 2)
    demo = tmp_path / "demo"
    folder = evaluate_reference(Pipeline(cfg, demo, say=lambda _m: None, policy_factory=Asked()),
                                ref)
    stages = [json.loads((RunLayout(folder).eval(i) / "eval.json").read_text())["meta"]["stage"]
              for i in ref.iterations]
    assert stages == [f"{ref.label}: after expert SFT",
                      f"{ref.label}: after MCTS-EP iteration 2, from iteration 1's SFT on B"]
    # and the demo's printed table, read from the folder, names the row as meta.stage does
    assert [r["stage"] for r in table_rows(stage_table(folder))] == [
        "after expert SFT", "after MCTS-EP iteration 2, from iteration 1's SFT on B"]


@pytest.mark.parametrize(("trained", "carried", "final"), [
    ((Adapted(0),), False, None),
    ((Adapted(0), Adapted(1, True), Adapted(1)), False, Adapted(1)),  # after DPO (the paper)
    ((Adapted(0), Adapted(1, True)), False, Adapted(1, True)),  # no DPO trained: SFT on B's
    ((Adapted(0), Adapted(1, True), Adapted(1), Adapted(2, True), Adapted(2)), True,
     Adapted(2, True)),  # the run carries SFT on B on: that line is its policy
    ((Adapted(0), Adapted(1, True), Adapted(1), Adapted(2, True)), False, Adapted(2, True)),
])
def test_the_final_adapter_is_the_last_iterations_policy(
    trained: tuple[Adapted, ...], carried: bool, final: Adapted | None
) -> None:
    assert final_adapter(trained, carried) == final


def test_a_headline_file_leads_the_demo_to_a_branch_and_its_sft_on_b_adapter(
    base_model: Path, tmp_path: Path
) -> None:
    """A results folder whose best chain is a branch measuring SFT on B (no DPO trained):
    its HEADLINE names the branch, and the demo evaluates that branch's SFT-on-B adapter into
    the reference folder's eval_sft, named as the run names that stage."""
    folder = f"{DATE}-generated-reference"
    generated = RunConfig(env=EnvConfig(name="generated"))
    fake_archive(tmp_path, folder, generated, str(base_model))  # run/: iterations 0 and 2
    branch = fake_archive(tmp_path, folder, generated, str(base_model), iterations=(0,),
                          sft=(1,), archive="branch_b5")
    results = tmp_path / "results" / folder
    (results / "HEADLINE").write_text("# the README's headline row\nbranch_b5\n")
    cfg, said = tiny(base_model), []
    ref = plan_reference(cfg, say=said.append, roots=[tmp_path])
    assert ref is not None and ref.archive == branch and ref.adapters == (Adapted(0),
                                                                          Adapted(1, True))
    assert ref.name == f"results/{folder}/branch_b5"
    assert said[-1].endswith("its adapters after expert SFT and after SFT on B, iteration 1 "
                             "(w/o DPO) are evaluated on the same tasks after this demo's own "
                             "stages")
    assert archive_of(results) == branch  # --reference RESULTS follows it too
    asked = Asked()
    out = evaluate_reference(Pipeline(cfg, tmp_path / "demo", say=lambda _m: None,
                                      policy_factory=asked), ref)
    layout = RunLayout(out)
    assert asked.adapters == [layout.adapter(0), layout.adapter_sft(1)]
    report = json.loads((layout.eval_sft(1) / "eval.json").read_text())
    assert report["meta"]["stage"] == f"{ref.label}: after SFT on B, iteration 1 (w/o DPO)"
    assert [str(v) for v in stage_table(out).columns[0].cells] == [
        "after expert SFT", "after SFT on B, iteration 1 (w/o DPO)"]

    (results / "HEADLINE").write_text("branch_b9\n")  # a folder that is not there
    with pytest.raises(ArchiveError, match=r"HEADLINE: names 'branch_b9', not an archive"):
        plan_reference(cfg, say=said.append, roots=[tmp_path])


def test_alfworld_adapters_play_generated_games_and_the_label_says_so(tmp_path: Path) -> None:
    smol = "/home/someone/.cache/mctsep/models/smollm2-135m-instruct"  # PEFT records the path
    alfworld = RunConfig(env=EnvConfig(name="alfworld"))
    fake_archive(tmp_path, "2026-12-21-alfworld-reference", alfworld, smol)
    demo, said = demo_config("generated"), []  # the embedded default model, as the demo runs
    ref = plan_reference(demo, say=said.append, roots=[tmp_path])
    assert ref is not None and ref.iterations == (0, 2) and ref.env == "alfworld"
    assert ref.label == ("reference run (results/2026-12-21-alfworld-reference, trained on "
                         "alfworld games)")
    # the demo's own environment first, though older
    fake_archive(tmp_path, "2026-12-19-generated-reference",
                 RunConfig(env=EnvConfig(name="generated")), smol)
    again = plan_reference(demo, say=said.append, roots=[tmp_path])
    assert again is not None and again.name == "results/2026-12-19-generated-reference"
    # and of one environment's, the newest
    fake_archive(tmp_path, "2026-12-22-generated-reference",
                 RunConfig(env=EnvConfig(name="generated")), smol)
    newest = plan_reference(demo, say=said.append, roots=[tmp_path])
    assert newest is not None and newest.name == "results/2026-12-22-generated-reference"


def test_a_reference_that_does_not_fit_is_left_out_with_one_line(
    repo: Path, tmp_path: Path
) -> None:
    smol = "HuggingFaceTB/SmolLM2-135M-Instruct"
    demo = demo_config("generated")
    said: list[str] = []
    shop = fake_archive(tmp_path, "2026-12-21-generated-reference",  # named one, holds another
                        RunConfig(env=EnvConfig(name="webshop")), smol)
    assert plan_reference(demo, say=said.append, roots=[tmp_path]) is None
    assert said == ["reference run results/2026-12-21-generated-reference left out: trained on "
                    "webshop, the demo plays generated"]
    said.clear()
    alfworld = RunConfig(env=EnvConfig(name="alfworld"))
    other = fake_archive(tmp_path, "other-model", alfworld, "/models/SmolLM2-360M-Instruct")
    assert plan_reference(demo, other, say=said.append) is None
    assert said == [f"reference run {tmp_path / 'results' / 'other-model'} left out: its "
                    "adapters were trained on /models/SmolLM2-360M-Instruct, the demo runs "
                    "SmolLM2-135M-Instruct"]
    # a generated reference does not play the real games' demo (only ALFWorld's play generated)
    said.clear()
    assert plan_reference(demo_config("alfworld"), shop.parent, say=said.append) is None
    assert said[0].endswith("trained on webshop, the demo plays alfworld")
    said.clear()
    untrained = fake_archive(tmp_path, "untrained", alfworld, smol, iterations=())
    assert plan_reference(demo, untrained, say=said.append) is None
    assert said[0].endswith("holds no adapter after expert SFT (iter_0/adapter) yet")
    # the real tiny run's adapters fit its tiny model, not the demo's default
    said.clear()
    assert plan_reference(demo, say=said.append, roots=[repo]) is None
    assert re.search(r"trained on .*tiny-llama, the demo runs SmolLM2-135M-Instruct$", said[0])


def test_without_a_reference_the_demo_says_so_once(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    said: list[str] = []
    assert plan_reference(demo_config("generated"), say=said.append, roots=[tmp_path]) is None
    assert said == ["no reference run is committed yet (results/<date>-generated-reference/run "
                    "or results/<date>-alfworld-reference/run): the table shows this demo's "
                    "stages only"]
    # the results of the repository around the working folder are searched first
    (tmp_path / "results").mkdir()
    (tmp_path / "runs").mkdir()
    monkeypatch.chdir(tmp_path / "runs")
    assert search_roots()[0] == tmp_path.resolve()


def test_one_function_names_every_stage_for_the_demos_table_and_the_report(
    tmp_path: Path,
) -> None:
    """The run summary's stage names (run_cmd.stage_table, the report's Stage.summary) and a
    reference's evaluations (meta.stage) come from reference.stage_name alone."""
    root = full_run(tmp_path / "run", eval_sft=True, without_b=True)
    names = ["base model", "after expert SFT", "after DPO on P only, iteration 1 (w/o B)",
             "after SFT on B, iteration 1 (w/o DPO)", "after MCTS-EP iteration 1"]
    stages = load_run(root).evaluated()
    assert [stage_name(s.iteration, s.before_dpo, s.without_b) for s in stages] == names
    assert [s.summary for s in stages] == names
    assert [str(v) for v in stage_table(root).columns[0].cells] == names
    assert not hasattr(run_cmd, "summary_label")  # folded into stage_name


def test_the_label_the_demo_recorded_is_read_back_from_its_reference_folder() -> None:
    elsewhere = label_of("/data/2026-12-21-alfworld-reference", "alfworld", "generated")
    assert elsewhere == ("reference run (/data/2026-12-21-alfworld-reference, trained on "
                         "alfworld games)")
    said = [("after expert SFT", row_label(elsewhere, "after expert SFT"))]
    assert recorded_label("2026-12-21-alfworld-reference", said, "generated") == elsewhere
    # an unreadable or foreign meta.stage is passed over for the next stage's
    said = [("after expert SFT", None), ("after expert SFT", "iter_0"),
            ("after MCTS-EP iteration 3", ": after MCTS-EP iteration 3"), *said]
    assert recorded_label("2026-12-21-alfworld-reference", said, "generated") == elsewhere
    # files that do not say it: named as a committed reference, trained on its slug's games
    slug = "2026-12-21-alfworld-reference"
    assert recorded_label(slug, [], "generated") == label_of(f"results/{slug}", "alfworld",
                                                             "generated")
    assert recorded_label(slug, [], "alfworld") == f"reference run (results/{slug})"
    assert recorded_label("mine", [], None) == "reference run (results/mine)"


def test_reference_names_an_archive_three_ways(tmp_path: Path) -> None:
    archive = fake_archive(tmp_path, f"{DATE}-alfworld-reference",
                           RunConfig(env=EnvConfig(name="alfworld")), "x")
    assert archive_of(archive) == archive
    assert archive_of(archive.parent) == archive  # the results folder
    assert archive_of(archive / "ARCHIVE.json") == archive
    with pytest.raises(ArchiveError, match="not a reference run's archive"):
        archive_of(tmp_path / "runs")


@pytest.mark.slow
def test_the_demo_prints_reference_rows_beside_its_own_and_resumes(
    repo: Path, base_model: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """`mctsep demo` end to end on the tiny model: first with no reference committed (today's
    table), then with one (its rows after the demo's, the demo's own stages not redone)."""
    monkeypatch.setattr(run_cmd, "demo_config", lambda env: tiny(base_model))
    monkeypatch.setattr(reference_module, "search_roots", lambda: [tmp_path / "empty"])
    out = tmp_path / "demo"
    argv = ["demo", "--out", str(out), "--env", "generated"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "no reference run is committed yet" in printed
    assert re.search(r"\| after expert SFT +\|", printed) and f"{LIVE}:" not in printed
    assert not (out / "reference").exists()

    monkeypatch.setattr(reference_module, "search_roots", lambda: [repo])
    assert main(argv) == 0
    printed = capsys.readouterr().out
    label = f"reference run ({GENERATED})"
    assert re.search(rf"\| {LIVE}: after expert SFT +\| +2 \|", printed)
    assert re.search(rf"\| {re.escape(label)}: after expert SFT +\| +2 \|", printed)
    assert re.search(rf"\| {re.escape(label)}: after MCTS-EP iteration 1 +\| +2 \|", printed)
    assert "phase 1: SFT" not in printed  # the demo's own stages were done
    evals = sorted((out / "reference").rglob("eval.json"))
    assert len(evals) == 2
    mtimes = [p.stat().st_mtime_ns for p in evals]

    assert main(argv) == 0  # resumed: the reference's evaluations are not played again
    assert [p.stat().st_mtime_ns for p in evals] == mtimes
    assert f"{LIVE}:" in capsys.readouterr().out
    assert main([*argv, "--no-reference"]) == 0
    assert f"{LIVE}:" not in capsys.readouterr().out
    assert main([*argv, "--reference", str(tmp_path / "nowhere")]) == 2
