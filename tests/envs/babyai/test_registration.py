"""BabyAI as the layers above see it: two registered names, its prompts, and the CLI."""

from __future__ import annotations

import io

import pytest

from mctsep.cli.app import main
from mctsep.config import RunConfig
from mctsep.envs import registry
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.prompt import SYSTEM_PROMPT, VISUAL_SYSTEM_PROMPT
from mctsep.policy.prompts import SYSTEM_PROMPT as PAPER_PROMPT


@pytest.mark.parametrize(("name", "mode", "prompt"), [("babyai", "text", SYSTEM_PROMPT),
                                                      ("babyai_visual", "visual",
                                                       VISUAL_SYSTEM_PROMPT)])
def test_the_specs(name: str, mode: str, prompt: str) -> None:
    assert name in registry.names()
    spec = registry.get(name)
    assert (spec.train_split, spec.eval_split, spec.metric) == ("train", "test", "success")
    assert spec.task_types == ("GoToRedBallGrey", "GoToLocal", "PickupLoc", "PutNextLocal",
                               "Open")
    assert spec.system_prompt == prompt and prompt != PAPER_PROMPT
    engine = spec.make(20)
    assert isinstance(engine, BabyAIEnv) and (engine.mode, engine.max_steps) == (mode, 20)
    tasks = spec.tasks(None).tasks("valid")
    assert {t.env for t in tasks} == {name} and registry.engine_of(tasks[0]) is spec
    assert registry.slug_of(tasks[8]) == "PutNextLocal-1000000001"
    assert registry.resolve_task(tasks[8]) == tasks[8]
    assert spec.version(None).startswith("minigrid 3.2.0; babyai tasks v1: GoToRedBallGrey")
    assert "test 2000000000-2000000049" in spec.version(None)
    assert spec.start_progress is not None and spec.start_progress(tasks[0]) == 0.0
    assert RunConfig.model_validate({"env": {"name": name}}).policy.system_prompt == prompt


def test_the_prompts_name_every_action() -> None:
    for prompt in (SYSTEM_PROMPT, VISUAL_SYSTEM_PROMPT):
        assert all(f"- {a}: " in prompt for a in ("turn left", "go forward", "pick up",
                                                   "drop", "toggle"))
    assert "image" in VISUAL_SYSTEM_PROMPT and "image" not in SYSTEM_PROMPT


def test_mctsep_envs_expert_and_play(capsys, monkeypatch) -> None:
    assert main(["envs", "expert", "--env", "babyai", "--limit", "10"]) == 0
    out = capsys.readouterr().out
    assert "| all             |        10 / 10 |" in out and "| Open            |" in out
    monkeypatch.setattr("sys.stdin", io.StringIO("actions\nturn left\nfoo\nundo\nquit\n"))
    assert main(["envs", "play", "--env", "babyai", "--task", "3"]) == 0
    out = capsys.readouterr().out
    assert "PutNextLocal babyai:BabyAI-PutNextLocal-v0/2000000000" in out
    assert "Your task is to: put the purple box next to the grey key" in out
    assert "(back to step 1)" in out
