"""A branch of a finished run (``mctsep branch``): the stages before iteration 1's DPO come over
byte for byte, a mining change derives P again from the same trees, DPO and what follows are
redone by ``mctsep run --resume``, and a change an earlier stage read is refused, leaving
nothing behind."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.archive import pack, remembered
from mctsep.branch import BRANCHED, BranchError, branch, redone, stale_timing
from mctsep.cli.app import main
from mctsep.collect.writer import b_of, pairs_of
from mctsep.core.folder import FolderError
from mctsep.core.layout import RunLayout
from mctsep.pipeline import Pipeline, load_config
from mctsep.provenance import claim, run_settings
from mctsep.search.tree import Tree
from mctsep.train.datasets import dpo_rows, read_jsonl, sft_rows
from tests.test_loop import guide_for, run_config

pytestmark = pytest.mark.slow
WEIGHTS = "adapter_model.safetensors"


@pytest.fixture(scope="module")
def finished(base_model: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """A whole tiny run (phase 1, one iteration, evaluations) and the scripted guide it used."""
    root = tmp_path_factory.mktemp("source") / "run"
    cfg = run_config(base_model)
    guide = guide_for(Pipeline(cfg, root))
    with claim(root, "run", run_settings(cfg)):  # as `mctsep run` does: settings.json recorded
        Pipeline(cfg, root, say=lambda _m: None, policy_factory=lambda _a: guide).run()
    assert RunLayout(root).eval(1).joinpath("eval.json").is_file()
    return root, guide


def kept_files(layout: RunLayout) -> list[Path]:
    return [layout.adapter(0) / WEIGHTS, layout.adapter_sft(1) / WEIGHTS,
            layout.iteration(0) / "expert_sft.jsonl", layout.eval_sft(1) / "eval.json",
            layout.eval_base / "eval.json", *sorted((layout.search(1) / "trees").glob("*.json"))]


def unordered(rows: list[dict]) -> list[str]:
    """Rows compared as a multiset: the search writes them in task order, not tree-file order."""
    return sorted(json.dumps(row, sort_keys=True) for row in rows)


def trees_of(layout: RunLayout) -> list[Tree]:
    return [Tree.load(p) for p in sorted((layout.search(1) / "trees").glob("*.json"))]


def branched(finished: tuple[Path, object], out: Path, setting: str,
             said: list[str]) -> tuple[RunLayout, RunLayout]:
    """The source's layout and the branch's, made with one ``--set``."""
    source, _ = finished
    branch(source, out, [setting], say=said.append)
    return RunLayout(source), RunLayout(out)


def test_a_mining_change_derives_p_again_from_the_trees_and_redoes_dpo(
    finished: tuple[Path, object], tmp_path: Path
) -> None:
    source, guide = finished
    out, said = tmp_path / "margin", []
    src, layout = branched(finished, out, "search.pair_margin=0.6", said)
    for path in kept_files(src):
        rel = path.relative_to(source)
        assert (out / rel).read_bytes() == path.read_bytes(), rel
    # removed: the search's marker, DPO's files and the evaluation after it; kept: B's rows
    assert not (layout.search(1) / "summary.json").exists()
    assert not layout.adapter(1).exists() and not layout.eval(1).exists()
    assert not (layout.iteration(1) / "dpo_train.jsonl").exists()
    timings = json.loads(layout.timings.read_text())
    assert "iteration 1: SFT on B" in timings and "iteration 1: DPO on P" not in timings
    assert load_config(out).search.pair_margin == 0.6
    record = json.loads((out / BRANCHED).read_text())
    assert record[0]["source"] == str(source) and record[0]["changed"] == {
        "search.pair_margin": [0.0, 0.6]}
    assert "from its trees" in said[0] and f"mctsep run --resume {out}" in said[0]

    # resumed: B and P derived from the kept trees under the new margin, then DPO and its eval
    resumed: list[str] = []
    Pipeline(load_config(out), out, say=resumed.append, policy_factory=lambda _a: guide).run()
    assert not any(m.startswith(("phase 1: SFT", "iteration 1: SFT on")) for m in resumed)
    cfg = load_config(out)
    expected = dpo_rows([p for t in trees_of(layout) for p in pairs_of(t, cfg.search)],
                        cfg.policy)
    assert unordered(read_jsonl(layout.search(1) / "dpo.jsonl")) == unordered(expected)
    assert len(expected) < len(read_jsonl(src.search(1) / "dpo.jsonl"))  # the margin drops some
    assert (layout.search(1) / "sft.jsonl").read_bytes() == \
        (src.search(1) / "sft.jsonl").read_bytes()
    assert (layout.adapter(1) / WEIGHTS).is_file() and (layout.eval(1) / "eval.json").is_file()
    for path in kept_files(src):  # nothing kept was written again
        rel = path.relative_to(source)
        assert (out / rel).read_bytes() == path.read_bytes(), rel


def test_a_dpo_change_from_an_archive_keeps_the_search_and_goes_through_the_cli(
    finished: tuple[Path, object], tmp_path: Path
) -> None:
    source, _ = finished
    archive = tmp_path / "archive"
    pack(source, archive)
    out = tmp_path / "rpo"
    assert main(["branch", str(archive), "--out", str(out), "--set", "train.rpo_alpha=0.5",
                 "--set", "parallel.workers=2"]) == 0
    layout = RunLayout(out)
    assert remembered(out) is None  # another run: a resume in place never packs over the source
    assert (layout.search(1) / "summary.json").is_file()  # the search is untouched
    assert not layout.adapter(1).exists() and layout.adapter_sft(1).is_dir()
    assert load_config(out).train.rpo_alpha == 0.5
    settings = json.loads((out / "settings.json").read_text())["settings"]
    assert settings["train.rpo_alpha"] == 0.5
    with claim(out, "run", run_settings(load_config(out))):  # what `run --resume` checks
        pass
    # and the source's own settings are another run's
    with pytest.raises(FolderError, match="train.rpo_alpha"), \
            claim(source, "run", run_settings(load_config(out))):
        pass
    # the branch of a branch records both
    again = tmp_path / "rpo_beta"
    branch(out, again, ["train.beta=0.1"], say=lambda _m: None)
    history = json.loads((again / BRANCHED).read_text())
    assert [list(h["changed"]) for h in history] == [
        ["parallel.workers", "train.rpo_alpha"], ["train.beta"]]


def branched_sft_on_b(finished: tuple[Path, object], out: Path, setting: str,
                      change: list[object], said: list[str]) -> tuple[RunLayout, RunLayout]:
    """A branch changing one of SFT on B's settings, checked as recorded: expert SFT came over
    byte for byte; SFT on B, its evaluation and DPO's are gone."""
    src, layout = branched(finished, out, setting, said)
    key = setting.split("=", 1)[0]
    assert json.loads((out / BRANCHED).read_text())[0]["changed"] == {key: change}
    assert (layout.adapter(0) / WEIGHTS).read_bytes() == (src.adapter(0) / WEIGHTS).read_bytes()
    assert not layout.adapter_sft(1).exists() and not layout.eval_sft(1).exists()
    assert not layout.adapter(1).exists() and not layout.eval(1).exists()
    return src, layout


def test_an_sft_on_b_change_redoes_sft_on_b_its_eval_and_dpo_and_keeps_the_search(
    finished: tuple[Path, object], tmp_path: Path
) -> None:
    _, guide = finished
    out, said = tmp_path / "b_epochs", []
    src, layout = branched_sft_on_b(finished, out, "train.b_epochs=3", [None, 3.0], said)
    assert (layout.search(1) / "summary.json").is_file()  # the search and its rows are kept
    timings = json.loads(layout.timings.read_text())
    assert "iteration 1: search" in timings and "iteration 1: SFT on B" not in timings
    assert "iteration 1: eval after SFT on B" not in timings
    assert "SFT on B, its evaluation" in said[0]

    resumed: list[str] = []
    Pipeline(load_config(out), out, say=resumed.append, policy_factory=lambda _a: guide).run()
    assert any(m.startswith("iteration 1: SFT on") for m in resumed)
    assert not any(m.startswith(("phase 1: SFT", "iteration 1: MCTS")) for m in resumed)
    log = json.loads((layout.adapter_sft(1) / "training_log.json").read_text())
    # SFT on B trained with b_epochs in place of epochs; expert SFT's record is the source's
    assert log["config"]["epochs"] == 3.0
    expert = json.loads((layout.adapter(0) / "training_log.json").read_text())
    assert expert["config"]["epochs"] == load_config(out).train.epochs != 3.0
    assert (layout.eval_sft(1) / "eval.json").is_file() and (layout.eval(1) / "eval.json").is_file()


def test_a_b_mining_change_derives_b_again_and_redoes_sft_on_b(
    finished: tuple[Path, object], tmp_path: Path
) -> None:
    _, guide = finished
    out, said = tmp_path / "beyond_greedy", []
    src, layout = branched_sft_on_b(finished, out, "search.b_rule=beyond_greedy",
                                    ["all", "beyond_greedy"], said)
    assert not (layout.search(1) / "summary.json").exists()
    assert "B and P from its trees, SFT on B, its evaluation" in said[0]

    Pipeline(load_config(out), out, say=lambda _m: None, policy_factory=lambda _a: guide).run()
    cfg = load_config(out)
    expected = sft_rows([t for tree in trees_of(layout) for t in b_of(tree, cfg.search)],
                        cfg.policy)
    assert len(expected) < len(read_jsonl(src.search(1) / "sft.jsonl"))  # greedy wins left out
    assert unordered(read_jsonl(layout.search(1) / "sft.jsonl")) == unordered(expected)
    # P is mined as before; SFT on B and everything after it trained again
    assert unordered(read_jsonl(layout.search(1) / "dpo.jsonl")) == \
        unordered(read_jsonl(src.search(1) / "dpo.jsonl"))
    assert (layout.adapter_sft(1) / WEIGHTS).is_file() and (layout.eval(1) / "eval.json").is_file()


def test_an_sft_on_b_change_keeps_the_without_b_ablation(tmp_path: Path) -> None:
    """w/o B is DPO on P from the expert-SFT adapter: it reads nothing of SFT on B."""
    layout = RunLayout(tmp_path)
    ablation = layout.without_b
    ablation.mkdir(parents=True)
    stale = redone(layout, {"train.b_epochs": (None, 2.0)})
    assert layout.without_b.parent not in stale
    assert layout.without_b.parent in redone(layout, {"train.rpo_alpha": (0.0, 1.0)})
    assert stale_timing("ablation w/o B: eval", {"train.rpo_alpha": (0.0, 1.0)})
    assert not stale_timing("ablation w/o B: eval", {"train.b_epochs": (None, 2.0)})
    assert stale_timing("iteration 1: SFT on B", {"train.b_epochs": (None, 2.0)})
    assert not stale_timing("iteration 1: SFT on B", {"train.rpo_alpha": (0.0, 1.0)})
    rule = {"search.b_rule": ("all", "beyond_greedy")}
    assert layout.without_b.parent not in redone(layout, rule)
    assert stale_timing("iteration 1: SFT on B", rule)


def test_more_iterations_keep_every_stage_and_run_only_the_new_ones(
    finished: tuple[Path, object], tmp_path: Path
) -> None:
    _, guide = finished
    out, said = tmp_path / "longer", []
    src, layout = branched(finished, out, "loop.iterations=2", said)
    assert load_config(src.root).loop.iterations == 1
    assert said[0].endswith(f"`mctsep run --resume {out}` runs iteration 2")
    kept = [*kept_files(layout), layout.adapter(1) / WEIGHTS, layout.eval(1) / "eval.json"]
    for path in kept:
        assert path.read_bytes() == (src.root / path.relative_to(out)).read_bytes()
    assert json.loads(layout.timings.read_text()) == json.loads(src.timings.read_text())

    resumed: list[str] = []
    Pipeline(load_config(out), out, say=resumed.append, policy_factory=lambda _a: guide).run()
    assert not any(m.startswith(("phase 1", "iteration 1")) for m in resumed)
    assert any(m.startswith("iteration 2: MCTS") for m in resumed)
    assert (layout.eval(2) / "eval.json").is_file()


@pytest.mark.parametrize(("sets", "message"), [
    (["loop.iterations=0"], "it never drops finished ones"),
    (["search.c_puct=2.0"], "phase 1 or the search reads it"),
    (["train.learning_rate=0.1"], "phase 1 or the search reads it"),
    (["train.beta=0.5"], "already has these values"),
    ([], "at least one --set"),
    (["train.no_such_key=1"], "no such key"),
])
def test_a_change_an_earlier_stage_read_is_refused_and_leaves_nothing(
    finished: tuple[Path, object], tmp_path: Path, sets: list[str], message: str
) -> None:
    source, _ = finished
    out = tmp_path / "branch"
    with pytest.raises(Exception, match=message):
        branch(source, out, sets, say=lambda _m: None)
    assert list(tmp_path.iterdir()) == []  # no branch, no staging folder


def test_a_taken_out_or_a_folder_that_is_no_run_is_refused(
    finished: tuple[Path, object], tmp_path: Path
) -> None:
    source, _ = finished
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "file").write_text("x")
    with pytest.raises(BranchError, match="exists: a branch is a new run folder"):
        branch(source, taken, ["train.beta=0.1"])
    with pytest.raises(BranchError, match="not a run folder or a run archive"):
        branch(tmp_path / "nowhere", tmp_path / "b", ["train.beta=0.1"])
