"""Packing inside a long stage (``Pipeline(pack_every=...)``, ``mctsep run --pack-every``): the
archive gains a search's trees and an evaluation's episodes as they finish, not only when the
stage does, so a machine gone mid-stage leaves them to resume from."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

import mctsep.pipeline as pipeline_module
from mctsep.core.layout import RunLayout
from mctsep.pipeline import Pipeline
from tests.test_loop import guide_for, run_config


def packs_seen(monkeypatch: pytest.MonkeyPatch, layout: RunLayout) -> list[dict[str, Any]]:
    """What the run folder held at each pack: the search's trees and the expert-SFT
    evaluation's episodes, and whether each stage had finished."""
    seen: list[dict[str, Any]] = []
    pack = pipeline_module.pack

    def spy(run: Path, dest: Path, **kwargs: Any) -> Any:
        search, evaluation = layout.search(1), layout.eval(0)
        seen.append({
            "trees": len(list((search / "trees").glob("*.json"))),
            "search_done": (search / "summary.json").exists(),
            "episodes": len(list((evaluation / "episodes").glob("*.json"))),
            "eval_done": (evaluation / "eval.json").exists(),
        })
        return pack(run, dest, **kwargs)

    monkeypatch.setattr(pipeline_module, "pack", spy)
    return seen


@pytest.mark.slow
def test_a_search_and_an_evaluation_are_packed_as_their_tasks_finish(
    base_model: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = run_config(base_model)  # 3 searched tasks, 3 evaluated
    root, archive = tmp_path / "run", tmp_path / "archive"
    layout = RunLayout(root)
    guide = guide_for(Pipeline(cfg, root))
    seen = packs_seen(monkeypatch, layout)
    Pipeline(cfg, root, policy_factory=lambda _a: guide, archive=archive, pack_every=0.0).run(
        only=["D_expert", "expert SFT", "eval: after expert SFT", "iteration 1: search"])
    mid_search = [s["trees"] for s in seen if not s["search_done"] and s["trees"]]
    mid_eval = [s["episodes"] for s in seen if not s["eval_done"] and s["episodes"]]
    assert mid_search == [1, 2, 3] and mid_eval == [1, 2, 3]
    assert len(list((archive / "iter_1" / "search" / "trees").glob("*.json.gz"))) == 3


@pytest.mark.slow
def test_without_pack_every_a_stage_is_packed_once_when_it_ends(
    base_model: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = run_config(base_model)
    root = tmp_path / "run"
    layout = RunLayout(root)
    guide = guide_for(Pipeline(cfg, root))
    seen = packs_seen(monkeypatch, layout)
    Pipeline(cfg, root, policy_factory=lambda _a: guide, archive=tmp_path / "archive").run(
        only=["D_expert", "expert SFT", "eval: after expert SFT"])
    assert len(seen) == 3  # one pack after each stage
    assert [s["eval_done"] for s in seen] == [False, False, True]
