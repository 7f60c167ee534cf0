"""Algorithm 1 end to end on generated games with a tiny model: adapters, datasets, metrics, and
a run killed mid-stage that resumes, from its archive on a fresh folder (another machine),
without redoing finished stages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.archive import tensor_dtypes, unpack
from mctsep.config import (
    ConfigError,
    EnvConfig,
    LoopConfig,
    PolicyConfig,
    RunConfig,
    search_preset,
)
from mctsep.core.layout import RunLayout
from mctsep.envs.alfworld import AlfworldEnv
from mctsep.pipeline import Pipeline, load_config, split_by_task
from tests.search.fakes import PlanGuide
from tests.train.conftest import tiny_config

pytestmark = pytest.mark.slow


def guide_for(pipeline: Pipeline) -> PlanGuide:
    """Walkthroughs of every task the pipeline will search or evaluate."""
    env, plans = AlfworldEnv(), {}
    searched = pipeline.search_tasks(1)
    for task in searched + pipeline.eval_tasks():
        observation = env.reset(task)
        plans[observation] = env.expert() or []
    return PlanGuide(plans)


def run_config(base_model: Path) -> RunConfig:
    return RunConfig(
        env=EnvConfig(name="generated", max_steps=12),
        policy=PolicyConfig(model=str(base_model)),
        search=search_preset("tiny", max_moves=10, max_depth=4, simulations=6, c_puct=5.0),
        train=tiny_config(max_steps=2, batch_size=2, max_length=1024, adapter_dtype="float16"),
        loop=LoopConfig(iterations=1, expert_split="train", expert_tasks=6, search_split="train",
                        search_tasks=3, eval_split="test", eval_limit=3, heldout_fraction=0.34,
                        eval_sft_on_b=True),
    )


def test_one_iteration_end_to_end_and_resume_after_a_kill(base_model: Path, tmp_path: Path) -> None:
    cfg, root = run_config(base_model), tmp_path / "run"
    guide = guide_for(Pipeline(cfg, root))
    said: list[str] = []

    def kill_at_dpo(message: str) -> None:
        said.append(message)
        if message.startswith("iteration 1: DPO"):
            raise KeyboardInterrupt  # the process dies in the middle of the DPO stage

    archive = tmp_path / "results" / "run"
    with pytest.raises(KeyboardInterrupt):
        Pipeline(cfg, root, say=kill_at_dpo, policy_factory=lambda _a: guide,
                 archive=archive).run()
    layout = RunLayout(root)
    weights = "adapter_model.safetensors"
    # adapters rounded when trained (train.adapter_dtype), so the archive holds them bit for bit
    assert tensor_dtypes(layout.adapter_sft(1) / weights) == {"float16"}
    assert (archive / "iter_1" / "adapter_sft" / weights).read_bytes() == \
        (layout.adapter_sft(1) / weights).read_bytes()
    assert (archive / "iter_1" / "search" / "summary.json.gz").is_file()
    assert not list(archive.rglob("*pending*"))  # the killed DPO stage is not archived
    assert (layout.adapter(0) / "adapter_model.safetensors").exists()
    assert (layout.adapter_sft(1) / "adapter_model.safetensors").exists()
    assert not layout.adapter(1).exists()  # the killed stage left nothing half-written
    # the "w/o DPO" row: evaluated after SFT on B, before DPO began
    assert json.loads((layout.eval_sft(1) / "eval.json").read_text())["meta"]["stage"] == \
        "after SFT on B 1"
    done = [layout.adapter(0) / weights, layout.adapter_sft(1) / weights,
            layout.search(1) / "summary.json"]
    finished = {p.relative_to(root): p.stat().st_mtime_ns for p in done}

    # continue on "another machine": a fresh folder unpacked from the archive alone
    fresh = tmp_path / "fresh"
    assert unpack(archive, fresh) > 0
    resumed: list[str] = []
    Pipeline(load_config(fresh), fresh, say=resumed.append, policy_factory=lambda _a: guide,
             archive=archive).run()
    assert not any("SFT on" in m or "MCTS on" in m for m in resumed)  # finished stages skipped
    assert any(m.startswith("iteration 1: DPO") for m in resumed)
    for rel, mtime in finished.items():
        assert (fresh / rel).stat().st_mtime_ns == mtime, f"{rel} was redone"
    assert (archive / "iter_1" / "adapter" / weights).is_file()  # packed after the last stage
    root, layout = fresh, RunLayout(fresh)

    assert (layout.adapter(1) / "adapter_model.safetensors").exists()
    sft = (layout.search(1) / "sft.jsonl").read_text().splitlines()
    dpo = (layout.search(1) / "dpo.jsonl").read_text().splitlines()
    assert sft and dpo
    assert json.loads((layout.iteration(0) / "sft_log.json").read_text())  # TRL log_history
    assert json.loads((layout.iteration(1) / "dpo_log.json").read_text())
    pref = json.loads((layout.iteration(1) / "preference.json").read_text())
    assert pref["rows"] > 0 and 0.0 <= pref["after"]["accuracy"] <= 1.0
    assert len(pref["after"]["row_gaps"]) == pref["rows"]
    right = {w: sum(g > 0 for g in pref[w]["row_gaps"]) for w in ("before", "after")}
    assert pref["flips"]["to_right"] - pref["flips"]["to_wrong"] == right["after"] - right["before"]
    for stage in (layout.eval_base, layout.eval(0), layout.eval_sft(1), layout.eval(1)):
        report = json.loads((stage / "eval.json").read_text())
        assert report["overall"]["tasks"] == 3
    assert load_config(root) == cfg


def test_held_out_pairs_are_whole_tasks() -> None:
    rows = [{"task": f"t{i % 5}", "n": i} for i in range(20)]
    train, held = split_by_task(rows, 0.3, seed=0)
    assert train and held and len(train) + len(held) == 20
    assert {r["task"] for r in train}.isdisjoint({r["task"] for r in held})


def test_each_iteration_searches_tasks_no_earlier_one_did(tmp_path: Path) -> None:
    loop = LoopConfig(iterations=3, search_split="train", search_tasks=4, eval_split="test")
    cfg = RunConfig(env=EnvConfig(name="generated"), loop=loop)
    pipeline = Pipeline(cfg, tmp_path / "run")
    first, second, third = (pipeline.search_tasks(i) for i in (1, 2, 3))
    assert len(first) == len(second) == len(third) == 4
    assert not set(first) & set(second) and not (set(first) | set(second)) & set(third)
    everything = pipeline.source.tasks("train")
    assert first == pipeline.sample(everything, 4, "s1")  # iteration 1 is what it always was
    # the switch off (and every config written before it existed): a fresh sample of the split
    anew = Pipeline(cfg.model_copy(update={"loop": loop.model_copy(
        update={"unseen_search_tasks": False})}), tmp_path / "old")
    assert anew.search_tasks(2) == pipeline.sample(everything, 4, "s2")


def test_the_search_can_leave_out_the_games_phase_1_imitated(tmp_path: Path) -> None:
    loop = LoopConfig(iterations=2, expert_split="train", expert_tasks=6, search_split="train",
                      search_tasks=4, eval_split="test", search_unimitated_tasks=True)
    pipeline = Pipeline(RunConfig(env=EnvConfig(name="generated"), loop=loop), tmp_path / "run")
    imitated = set(pipeline.expert_tasks())
    first, second = pipeline.search_tasks(1), pipeline.search_tasks(2)
    assert len(imitated) == 6 and len(first) == len(second) == 4
    assert not (set(first) | set(second)) & imitated and not set(first) & set(second)
    # the split is too small for it: refused before anything runs, naming the levers
    total = len(pipeline.source.tasks("train"))
    with pytest.raises(ConfigError, match="lower loop.expert_tasks"):
        Pipeline(RunConfig(env=EnvConfig(name="generated"), loop=loop.model_copy(
            update={"expert_tasks": total - 5})), tmp_path / "small")


def test_evaluations_write_loop_eval_text_proposals_queries(tmp_path: Path, monkeypatch) -> None:
    """The evaluations' policy gets loop.eval_text_proposals (the search keeps
    policy.text_proposals), and eval.json records the number used."""
    import mctsep.policy.factory as factory

    built: list[PolicyConfig] = []

    def capture(config: PolicyConfig) -> PlanGuide:
        built.append(config)
        return PlanGuide({})  # no plan: every episode plays its first candidate to the cap

    monkeypatch.setattr(factory, "make_policy", capture)
    loop = LoopConfig(eval_split="test", eval_limit=1, eval_text_proposals=1)
    cfg = RunConfig(env=EnvConfig(name="generated", max_steps=2), loop=loop,
                    policy=PolicyConfig(text_proposals=3))
    pipeline = Pipeline(cfg, tmp_path / "run")
    pipeline.evaluate(None, tmp_path / "run" / "eval_base", "base model")
    assert [c.text_proposals for c in built] == [1]
    meta = json.loads((tmp_path / "run" / "eval_base" / "eval.json").read_text())["meta"]
    assert meta["text_proposals"] == 1
    pipeline._policy(None)  # what the search builds on: policy.text_proposals, unchanged
    assert built[-1].text_proposals == 3
    same = Pipeline(cfg.model_copy(update={"loop": loop.model_copy(
        update={"eval_text_proposals": None})}), tmp_path / "other")
    same.evaluate(None, tmp_path / "other" / "eval_base", "base model")
    assert built[-1].text_proposals == 3
