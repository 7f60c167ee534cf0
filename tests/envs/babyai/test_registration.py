"""BabyAI as the layers above see it: one registered name with two modes, its prompts, the CLI."""

from __future__ import annotations

import io

import pytest

from mctsep.cli.app import main
from mctsep.config import RunConfig
from mctsep.envs import registry
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.prompt import (
    JSON_ANSWER,
    JSON_SYSTEM_PROMPT,
    SYSTEM_PROMPT,
    VISUAL_JSON_SYSTEM_PROMPT,
    VISUAL_SYSTEM_PROMPT,
)
from mctsep.policy.multimodal import MULTIMODAL_SYSTEM_PROMPT
from mctsep.policy.prompts import SYSTEM_PROMPT as PAPER_PROMPT


def test_the_spec() -> None:
    assert "babyai" in registry.names() and "babyai_visual" not in registry.names()
    spec = registry.get("babyai")
    assert (spec.train_split, spec.eval_split, spec.metric) == ("train", "test", "success")
    assert spec.task_types == ("GoToRedBallGrey", "GoToLocal", "PickupLoc", "PutNextLocal",
                               "Open")
    assert spec.modes == ("text", "visual") and spec.default_mode == "text"
    tasks = spec.tasks(None).tasks("valid")
    assert {t.env for t in tasks} == {"babyai"} and registry.engine_of(tasks[0]) is spec
    assert registry.slug_of(tasks[8]) == "PutNextLocal-1000000001"
    assert registry.resolve_task(tasks[8]) == tasks[8]
    assert spec.version(None).startswith("minigrid 3.2.0; babyai tasks v1: GoToRedBallGrey")
    assert "test 2000000000-2000000049" in spec.version(None)
    assert spec.start_progress is not None and spec.start_progress(tasks[0]) == 0.0


@pytest.mark.parametrize(("mode", "prompt", "json_prompt"), [
    (None, SYSTEM_PROMPT, JSON_SYSTEM_PROMPT),
    ("text", SYSTEM_PROMPT, JSON_SYSTEM_PROMPT),
    ("visual", VISUAL_SYSTEM_PROMPT, VISUAL_JSON_SYSTEM_PROMPT),
])
def test_each_mode_builds_its_engine_and_gives_its_prompts(mode, prompt, json_prompt) -> None:
    spec = registry.get("babyai")
    engine = registry.make_env("babyai", 20, mode)
    assert isinstance(engine, BabyAIEnv)
    assert (engine.mode, engine.max_steps) == (mode or "text", 20)
    assert spec.engine(7, mode).mode == engine.mode
    assert spec.prompt(mode, json_reply=False) == prompt != PAPER_PROMPT
    assert spec.prompt(mode, json_reply=True) == json_prompt
    data = {"env": {"name": "babyai", "mode": mode}}
    assert RunConfig.model_validate(data).policy.system_prompt == prompt
    vlm = RunConfig.model_validate({**data, "policy": {"backend": "vlm"}})
    assert vlm.policy.system_prompt == json_prompt


def test_the_prompts_name_every_action_and_the_json_ones_ask_the_papers_reply() -> None:
    for prompt in (SYSTEM_PROMPT, VISUAL_SYSTEM_PROMPT, JSON_SYSTEM_PROMPT,
                   VISUAL_JSON_SYSTEM_PROMPT):
        assert all(f"- {a}: " in prompt for a in ("turn left", "go forward", "pick up",
                                                   "drop", "toggle"))
    assert "image" in VISUAL_SYSTEM_PROMPT and "image" not in SYSTEM_PROMPT
    # the answer lines are the paper's Multi-Modal Prompt's, verbatim
    assert MULTIMODAL_SYSTEM_PROMPT.endswith(JSON_ANSWER)
    for prompt in (JSON_SYSTEM_PROMPT, VISUAL_JSON_SYSTEM_PROMPT):
        assert prompt.endswith(JSON_ANSWER) and "exactly one action" not in prompt
    assert VISUAL_JSON_SYSTEM_PROMPT.replace(JSON_ANSWER, "") == \
        VISUAL_SYSTEM_PROMPT.rsplit("- Your response", 1)[0]


def test_an_unknown_mode_is_a_one_line_error() -> None:
    from mctsep.core.errors import EnvError

    with pytest.raises(EnvError, match="no colour mode \\(it has text, visual\\)"):
        registry.make_env("babyai", 10, "colour")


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
    monkeypatch.setattr("sys.stdin", io.StringIO("go forward\nquit\n"))
    assert main(["envs", "play", "--env", "babyai", "--mode", "visual", "--task", "0"]) == 0
    assert "The image is your view" in capsys.readouterr().out
