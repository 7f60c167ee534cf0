"""Running some stages of a run now and the rest later (``Pipeline.run(only=...)``, ``mctsep run
--only``): a session's last half hour can go to an evaluation, which resumes task by task on any
machine, instead of a training stage that would be lost with the machine."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.cli.app import main
from mctsep.config import ConfigError, EnvConfig, LoopConfig, RunConfig
from mctsep.core.layout import RunLayout
from mctsep.pipeline import Pipeline, save_config
from tests.test_loop import guide_for, run_config


def test_the_plan_is_the_order_run_goes_through(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = RunConfig(env=EnvConfig(name="generated"),
                    loop=LoopConfig(iterations=2, eval_split="test", eval_without_b=True,
                                    eval_base_last=True))
    pipeline = Pipeline(cfg, tmp_path / "run")
    ran: list[str] = []
    monkeypatch.setattr(Pipeline, "stage", lambda _self, name, *_a: ran.append(name))
    pipeline.run()
    assert ran == pipeline.stage_names()
    assert ran[0] == "D_expert" and ran[-1] == "eval: base model"
    assert ran.index("ablation w/o B: eval") < ran.index("iteration 2: search")


def test_only_the_named_stage_runs_and_the_rest_waits(base_model: Path, tmp_path: Path) -> None:
    cfg = run_config(base_model)
    root = tmp_path / "run"
    layout = RunLayout(root)
    guide = guide_for(Pipeline(cfg, root))
    said: list[str] = []
    pipeline = Pipeline(cfg, root, say=said.append, policy_factory=lambda _adapter: guide)
    pipeline.run(only=["eval: base model"])
    report = json.loads((layout.eval_base / "eval.json").read_text())
    assert report["meta"]["stage"] == "base model" and report["overall"]["tasks"] == 3
    assert list(json.loads(layout.timings.read_text())) == ["eval: base model"]
    # nothing else ran: no D_expert, no adapter
    assert not (layout.iteration(0) / "expert_sft.jsonl").exists()
    assert not layout.adapter(0).exists()


def test_a_stage_whose_inputs_are_not_there_is_refused_naming_them(
    base_model: Path, tmp_path: Path
) -> None:
    root = tmp_path / "run"
    pipeline = Pipeline(run_config(base_model), root)
    with pytest.raises(ConfigError, match=r"iter_1/search/summary.json, which 'iteration 1: "
                       r"search' writes .*add --only 'iteration 1: search'"):
        pipeline.run(only=["iteration 1: SFT on B"])
    assert not RunLayout(root).timings.exists()
    # every file a stage reads is some earlier stage's output, the w/o B ablation's too
    cfg = run_config(base_model)
    cfg = cfg.model_copy(update={"loop": cfg.loop.model_copy(update={"eval_without_b": True})})
    planned = Pipeline(cfg, root).plan()
    assert "ablation w/o B: DPO on P" in [s.name for s in planned]
    for i, step in enumerate(planned):
        for need in step.needs:
            assert any(need in s.writes for s in planned[:i]), (step.name, need)


def test_an_unknown_stage_is_refused_before_anything_is_written(
    base_model: Path, tmp_path: Path
) -> None:
    root = tmp_path / "run"
    with pytest.raises(ConfigError, match=r"no such stage; its stages, in order: D_expert; "):
        Pipeline(run_config(base_model), root).run(only=["eval: base"])
    assert not RunLayout(root).config.exists()


def test_the_cli_names_the_stages_a_resumed_run_has(
    base_model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "run"
    save_config(run_config(base_model), RunLayout(root))
    assert main(["run", "--resume", str(root), "--only", "search"]) == 2
    err = " ".join(capsys.readouterr().err.split())  # one line, however the terminal wraps it
    assert "--only 'search': this run has no such stage" in err
    assert "iteration 1: search" in err
