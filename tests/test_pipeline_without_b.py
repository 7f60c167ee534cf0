"""The paper's "w/o B" ablation as a pipeline stage (``loop.eval_without_b``): after iteration 1,
DPO on iteration 1's P from the expert-SFT adapter, evaluated like every stage, packed, and
skipped once done, so a resumed run redoes nothing."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from mctsep.archive import MANIFEST, adapter_bytes, tensor_dtypes
from mctsep.config import EnvConfig, LoopConfig, RunConfig
from mctsep.core.errors import TrainError
from mctsep.core.layout import RunLayout
from mctsep.core.sampling import stratified, uniform
from mctsep.pipeline import Pipeline
from mctsep.train import dpo
from mctsep.train.datasets import read_jsonl, write_jsonl
from tests.test_loop import guide_for, run_config

WEIGHTS = "adapter_model.safetensors"
ABLATION = ["ablation w/o B: DPO on P", "ablation w/o B: eval"]


def with_loop(cfg: RunConfig, **loop: Any) -> RunConfig:
    return cfg.model_copy(update={"loop": cfg.loop.model_copy(update=loop)})


def stage_names(cfg: RunConfig, root: Path, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The stages ``Pipeline.run`` goes through, none of them run."""
    names: list[str] = []
    monkeypatch.setattr(Pipeline, "stage", lambda _self, name, *_a: names.append(name))
    Pipeline(cfg, root).run()
    return names


@pytest.mark.parametrize("iterations", [1, 2])
def test_the_ablation_comes_after_iteration_1s_stages_only_when_asked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, iterations: int,
) -> None:
    cfg = RunConfig(env=EnvConfig(name="generated"),
                    loop=LoopConfig(iterations=iterations, eval_split="test"))
    names = stage_names(with_loop(cfg, eval_without_b=True), tmp_path / "on", monkeypatch)
    after = names.index("iteration 1: eval after DPO") + 1
    assert names[after:after + 2] == ABLATION and names.count(ABLATION[0]) == 1
    assert names[after + 2:] == [n for n in names[after + 2:] if n.startswith("iteration 2")]
    assert not set(ABLATION) & set(stage_names(cfg, tmp_path / "off", monkeypatch))  # default


def test_the_base_evaluation_moves_after_every_other_stage_when_asked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    cfg = with_loop(RunConfig(env=EnvConfig(name="generated"),
                              loop=LoopConfig(iterations=2, eval_split="test")),
                    eval_without_b=True)
    first = stage_names(cfg, tmp_path / "first", monkeypatch)
    last = stage_names(with_loop(cfg, eval_base_last=True), tmp_path / "last", monkeypatch)
    assert first[1] == "eval: base model" and last[-1] == "eval: base model"
    assert last == [n for n in first if n != "eval: base model"] + ["eval: base model"]
    off = stage_names(with_loop(cfg, eval_base=False, eval_base_last=True), tmp_path / "off",
                      monkeypatch)
    assert "eval: base model" not in off


@pytest.mark.slow
def test_w_o_b_trains_iteration_1s_p_from_the_expert_adapter_and_is_skipped_on_resume(
    base_model: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
) -> None:
    cfg = with_loop(run_config(base_model), eval_without_b=True, eval_base=False,
                    eval_sft_on_b=False)
    cfg = cfg.model_copy(update={"train": cfg.train.model_copy(update={"reference": "start"})})
    root, archive = tmp_path / "run", tmp_path / "archive"
    layout = RunLayout(root)
    guide = guide_for(Pipeline(cfg, root))
    evaluated: list[Path | None] = []

    def policy(adapter: Path | None) -> Any:
        evaluated.append(adapter)
        return guide

    starts: list[tuple[Path | None, list[dict[str, Any]]]] = []
    train_dpo = dpo.train_dpo

    def spy(base: Any, rows: Any, out: Path, config: Any = None, adapter: Path | None = None,
            callbacks: Any = None) -> None:  # each DPO's start adapter and rows, then trained
        starts.append((adapter, list(rows)))
        train_dpo(base, rows, out, config, adapter=adapter, callbacks=callbacks)

    monkeypatch.setattr(dpo, "train_dpo", spy)

    def kill_at_ablation(message: str) -> None:
        if message.startswith("ablation w/o B: DPO on"):
            raise KeyboardInterrupt  # killed as the ablation's DPO begins

    with pytest.raises(KeyboardInterrupt):
        Pipeline(cfg, root, say=kill_at_ablation, policy_factory=policy, archive=archive).run()
    assert layout.adapter(1).is_dir() and not layout.adapter_without_b.exists()
    assert [s for s, _ in starts] == [layout.adapter_sft(1)]  # iteration 1's own DPO only

    said: list[str] = []
    evaluated.clear()
    Pipeline(cfg, root, say=said.append, policy_factory=policy, archive=archive).run()
    assert not any(m.startswith(("iteration 1: DPO", "phase 1: SFT")) for m in said)
    # iteration 1's training rows, trained from the expert-SFT adapter (no SFT on B)
    start, rows = starts[-1]
    assert start == layout.adapter(0) and len(starts) == 2
    assert rows == read_jsonl(layout.iteration(1) / "dpo_train.jsonl") and rows
    assert any(m.startswith(f"ablation w/o B: DPO on {len(rows)} pairs") for m in said)
    assert tensor_dtypes(layout.adapter_without_b / WEIGHTS) == {"float16"}  # adapter_dtype
    assert (layout.without_b / "dpo_log.json").is_file()
    pref = json.loads((layout.without_b / "preference.json").read_text())
    heldout = read_jsonl(layout.iteration(1) / "dpo_heldout.jsonl")
    assert (pref["train_rows"], pref["rows"]) == (len(rows), len(heldout))
    # margins against DPO's own pi_ref, the expert-SFT adapter it started from
    before, after = pref["before"], pref["after"]
    assert pref["margin_reference"] == "start" and before["margin"] == 0
    assert after["margin"] == pytest.approx(
        (sum(after["row_gaps"]) - sum(before["row_gaps"])) / len(heldout))
    # evaluated like every stage, from the ablation's own adapter, into its own folder
    assert evaluated == [layout.adapter_without_b]
    report = json.loads((layout.eval_without_b / "eval.json").read_text())
    assert report["overall"]["tasks"] == 3
    assert report["meta"]["stage"] == "ablation w/o B"
    assert report["meta"]["adapter"] == str(layout.adapter_without_b)
    timings = list(json.loads(layout.timings.read_text()))
    assert timings[timings.index("iteration 1: eval after DPO") + 1:] == ABLATION
    # packed: its adapter bit for bit (rounded when trained), its JSON files gzipped; DPO's
    # "start" reference stacks the expert adapter, so the archive stores the rank it adds
    packed = archive / "ablation" / "without_b"
    entry = json.loads((archive / MANIFEST).read_text())["files"][
        f"ablation/without_b/adapter/{WEIGHTS}"]
    assert entry["stacked_on"] == f"iter_0/adapter/{WEIGHTS}"
    assert adapter_bytes(archive, entry) == (layout.adapter_without_b / WEIGHTS).read_bytes()
    for rel in ("dpo_log.json", "preference.json", "eval/eval.json"):
        assert (packed / f"{rel}.gz").is_file(), rel
    assert not list(archive.rglob("*pending*"))

    # once done, a resumed run trains and evaluates nothing again
    mtimes = {p: p.stat().st_mtime_ns for p in (layout.adapter_without_b / WEIGHTS,
                                                layout.eval_without_b / "eval.json")}
    again: list[str] = []
    evaluated.clear()
    Pipeline(cfg, root, say=again.append, policy_factory=policy).run()
    assert len(starts) == 2 and evaluated == []
    assert not any("DPO" in m or m.startswith("eval ") for m in again)
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes


def fake_adapter(folder: Path) -> None:
    folder.mkdir(parents=True)
    (folder / "adapter_config.json").write_text("{}")
    (folder / WEIGHTS).write_bytes(b"expert weights")


def test_an_empty_p_copies_the_expert_adapter_and_says_so(tmp_path: Path) -> None:
    cfg = RunConfig(env=EnvConfig(name="generated"),
                    loop=LoopConfig(eval_split="test", eval_without_b=True))
    said: list[str] = []
    pipeline = Pipeline(cfg, tmp_path / "run", say=said.append)
    layout = pipeline.layout
    fake_adapter(layout.adapter(0))
    for name in ("dpo_train.jsonl", "dpo_heldout.jsonl"):
        write_jsonl(layout.iteration(1) / name, [])
    pipeline.dpo_without_b()
    assert (layout.adapter_without_b / WEIGHTS).read_bytes() == b"expert weights"
    assert said == ["ablation w/o B: P is empty; no DPO (iter_0/adapter copied unchanged)"]
    assert not (layout.without_b / "preference.json").exists()  # nothing was trained
    assert not (layout.without_b / "dpo_log.json").exists()
    said.clear()
    pipeline.dpo_without_b()  # done: skipped
    assert said == []


def test_without_iteration_1s_dpo_rows_the_ablation_says_which_file(tmp_path: Path) -> None:
    cfg = RunConfig(env=EnvConfig(name="generated"), loop=LoopConfig(eval_split="test"))
    pipeline = Pipeline(cfg, tmp_path / "run")
    fake_adapter(pipeline.layout.adapter(0))
    with pytest.raises(TrainError, match=r"iter_1/dpo_train.jsonl not found"):
        pipeline.dpo_without_b()
    assert not pipeline.layout.without_b.exists()


def test_expert_and_search_tasks_follow_task_sample_and_the_evaluation_does_not(
    base_model: Path, tmp_path: Path
) -> None:
    """``loop.task_sample`` changes what is trained on, never which tasks are evaluated."""
    cfg = with_loop(run_config(base_model), search_tasks=4, eval_sample="stratified")
    even = Pipeline(cfg, tmp_path / "a")
    kept = Pipeline(with_loop(cfg, task_sample="uniform"), tmp_path / "b")
    pool = even.source.tasks("train")
    assert kept.search_tasks(1) == uniform(pool, 4, "0:s1") != even.search_tasks(1)
    assert even.search_tasks(1) == stratified(pool, 4, "0:s1")
    assert kept.eval_tasks() == even.eval_tasks()
