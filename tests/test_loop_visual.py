"""MCTS-EP end to end on BabyAI's visual mode with the tiny Qwen2-VL, through the CLI:

    mctsep run --env babyai --mode visual --set policy.backend=vlm --model <tiny VLM> ...
    mctsep report <run>

Every stage runs on the vlm backend: expert SFT on rows with frames and the expert's notes, the
evaluations, MCTS whose trees keep their frames (PNG files beside them) and the notes the model
wrote, SFT on B and DPO on P with TRL on image rows, the held-out preference metrics, and the
report's tree pages with the frames. The model is the real one, loaded by the factory with each
stage's adapter; only its prior is tilted toward the bot's plan (``Steered``), so that a short
search of two tasks surely finds wins and preferences (the untrained tiny model would not): what
is under test is the mechanics, images flowing through every stage.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import pytest

from mctsep.cli.app import main
from mctsep.cli.options import build_config
from mctsep.core.frames import frame_sha
from mctsep.core.layout import RunLayout
from mctsep.core.state import State
from mctsep.envs.babyai.engine import BabyAIEnv
from mctsep.envs.babyai.prompt import VISUAL_JSON_SYSTEM_PROMPT
from mctsep.pipeline import Pipeline, load_config
from mctsep.policy.backends.vlm.policy import VLMPolicy
from mctsep.policy.base import greedy

pytestmark = pytest.mark.slow

SETS = ["policy.backend=vlm", "policy.device=cpu", "policy.dtype=float32",
        "policy.note_tokens=6", "env.max_steps=10", "search.max_moves=10",
        "search.critic_threshold=0.0", "loop.expert_tasks=2", "loop.search_tasks=2",
        "loop.eval_limit=2", "loop.heldout_fraction=0.5", "train.max_steps=1",
        "train.batch_size=2", "train.max_length=1024", "train.lora_dropout=0.0"]


class Steered:
    """The vlm policy (its notes, critic and prior all computed) with half of the prior on the
    bot's next action, so that greedy rollouts follow the plan. Plans are keyed by the task's
    first frame, which tells the tasks apart (their first texts repeat with the mission)."""

    def __init__(self, policy: VLMPolicy, plans: dict[str, list[str]]) -> None:
        self.policy = policy
        self.plans = plans
        self.stats = policy.stats
        self.dtype = policy.dtype

    def describe(self, state: State) -> str:
        return self.policy.describe(state)

    def critic(self, state: State) -> float:
        return self.policy.critic(state)

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        plan = self.plans.get(frame_sha(state.frame_at(0)), [])
        want = plan[state.depth] if state.depth < len(plan) else None
        probs = self.policy.prior(state, candidates)
        return [0.5 * p + 0.5 * (c == want) if want in candidates else p
                for p, c in zip(probs, candidates, strict=True)]

    def act(self, state: State, candidates: Sequence[str]) -> str:
        return greedy(self.prior(state, candidates), candidates)


def plans_of(pipeline: Pipeline) -> dict[str, list[str]]:
    env, plans = BabyAIEnv(mode="visual"), {}
    for task in pipeline.search_tasks(1) + pipeline.eval_tasks():
        env.reset(task)
        plans[frame_sha(env.frame())] = env.expert() or []
    return plans


def _rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _images_exist(rows: list[dict], folder: Path) -> None:
    for row in rows:
        assert row["images"] and all(p.startswith(("frames/", "search/frames/"))
                                     for p in row["images"])
        assert all((folder / p).is_file() for p in row["images"])


def test_mctsep_run_on_babyai_visual_with_the_tiny_vlm(tiny_vlm: Path, tmp_path: Path,
                                                        monkeypatch, capsys) -> None:
    root = tmp_path / "run"
    cfg = build_config(None, "tiny", SETS, default_preset="cpu", env="babyai", flags={
        "env.mode": "visual", "policy.model": str(tiny_vlm), "loop.iterations": 1})
    plans = plans_of(Pipeline(cfg, root))
    adapters: list[Path | None] = []
    build = Pipeline._policy

    def steered(self: Pipeline, adapter: Path | None, proposals: int | None = None) -> Steered:
        policy = build(self, adapter, proposals)  # the factory's VLMPolicy, the stage's adapter
        assert isinstance(policy, VLMPolicy)
        adapters.append(adapter)
        return Steered(policy, plans)

    monkeypatch.setattr(Pipeline, "_policy", steered)
    args = ["run", "--out", str(root), "--env", "babyai", "--mode", "visual", "--preset", "tiny",
            "--model", str(tiny_vlm), "--iterations", "1"]
    for item in SETS:
        args += ["--set", item]
    assert main(args) == 0, capsys.readouterr().err
    layout = RunLayout(root)
    assert load_config(root) == cfg
    assert cfg.policy.system_prompt == VISUAL_JSON_SYSTEM_PROMPT

    # D_expert: one row per step, the current frame, the expert's description as its note
    expert = _rows(layout.iteration(0) / "expert_sft.jsonl")
    _images_exist(expert, layout.iteration(0))
    seen = [json.loads(r["completion"][0]["content"])["what_you_see"] for r in expert]
    assert all(note.startswith("You see") for note in seen)

    # the search: trees whose nodes name their frames (files beside the trees) and notes
    search = layout.search(1)
    trees = sorted((search / "trees").glob("*.json"))
    assert len(trees) == 2
    for path in trees:
        data = json.loads(path.read_text())
        assert data["frames"] == "../frames"
        visited = [n for n in data["nodes"] if n["observation"] is not None]
        assert all((search / "frames" / f"{n['frame']}.png").is_file() for n in visited)
        assert all(isinstance(n["note"], str) for n in visited[1:])  # the model's own
    b, p = _rows(search / "sft.jsonl"), _rows(search / "dpo.jsonl")
    assert b and p
    _images_exist(b + p, search)
    for row in p:  # both replies carry the note written in the pair's state
        chosen, rejected = (json.loads(row[k][0]["content"]) for k in ("chosen", "rejected"))
        assert chosen["what_you_see"] == rejected["what_you_see"]
        assert chosen["action"] != rejected["action"]
    _images_exist(_rows(layout.iteration(1) / "dpo_train.jsonl"), layout.iteration(1))

    # every stage trained an adapter the vlm policy then loaded
    for adapter in (layout.adapter(0), layout.adapter_sft(1), layout.adapter(1)):
        assert (adapter / "adapter_model.safetensors").is_file()
    assert {layout.adapter(0), layout.adapter(1)} <= set(adapters) and None in adapters
    pref = json.loads((layout.iteration(1) / "preference.json").read_text())
    assert pref["rows"] > 0 and len(pref["after"]["row_gaps"]) == pref["rows"]
    for stage in (layout.eval_base, layout.eval(0), layout.eval(1)):
        report = json.loads((stage / "eval.json").read_text())
        assert report["overall"]["tasks"] == 2 and report["meta"]["mode"] == "visual"
        for episode in (stage / "episodes").glob("*.json"):
            played = json.loads(episode.read_text())
            assert len(played["notes"]) == played["steps"] > 0

    # the report's tree pages show the frames, from the run's own files, and the notes
    assert main(["report", str(root)]) == 0
    pages = sorted((root / "trees").glob("iter_1__*.html"))
    assert len(pages) == 2
    for page in pages:
        html = page.read_text()
        sources = [s.split('"')[0] for s in html.split('<img class="frame" src="')[1:]]
        assert sources and all((page.parent / s).resolve().is_file() for s in sources)
        assert "what_you_see" in html
