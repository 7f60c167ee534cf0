"""``loop.b_scope``: which B an iteration's SFT on B trains on. Under "all" iteration 2 trains on
iteration 1's B and its own, in one SFT run from the adapter iteration 1 hands on; under
"iteration" (the paper) on its own alone. A branch changing only the scope keeps iteration 2's
search."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.branch import redone, stale_timing
from mctsep.config import RunConfig
from mctsep.core.atomic import write_json
from mctsep.core.layout import RunLayout
from mctsep.pipeline import Pipeline
from mctsep.train.datasets import read_jsonl, write_jsonl
from mctsep.train.sft import train_sft
from tests.test_loop import run_config
from tests.train.conftest import tiny_config

SCOPE = {"loop.b_scope": ("iteration", "all")}


def scoped(base_model: Path, scope: str) -> RunConfig:
    """Two iterations; SFT on B one epoch of 2-row steps, so its step count counts its rows."""
    cfg = run_config(base_model)
    return cfg.model_copy(update={
        "loop": cfg.loop.model_copy(update={"iterations": 2, "b_scope": scope}),
        "train": tiny_config(max_steps=None, epochs=1.0, batch_size=2, max_length=1024,
                             adapter_dtype="float16")})


@pytest.mark.parametrize(("scope", "reads"), [("iteration", (2,)), ("all", (1, 2))])
def test_iteration_2s_sft_on_b_needs_the_searches_its_scope_names(
    base_model: Path, tmp_path: Path, scope: str, reads: tuple[int, ...]
) -> None:
    pipeline = Pipeline(scoped(base_model, scope), tmp_path / "run")
    layout = RunLayout(tmp_path / "run")
    needs = {s.name: s.needs for s in pipeline.plan()}
    found = [p for p in needs["iteration 2: SFT on B"] if p.name == "summary.json"]
    assert found == [layout.search(i) / "summary.json" for i in reads]
    assert needs["iteration 1: SFT on B"][0] == layout.search(1) / "summary.json"


@pytest.mark.slow
@pytest.mark.parametrize(("scope", "rows", "steps"), [("iteration", 2, 1), ("all", 6, 3)])
def test_under_all_iteration_2_trains_on_every_b_found_so_far(
    base_model: Path, tmp_path: Path, scope: str, rows: int, steps: int
) -> None:
    cfg = scoped(base_model, scope)
    root = tmp_path / "run"
    layout, said = RunLayout(root), []
    pipeline = Pipeline(cfg, root, say=said.append)
    pipeline.expert_rows_file()  # the generated games' walkthroughs stand in for B's rows
    expert = read_jsonl(layout.iteration(0) / "expert_sft.jsonl")
    for i, part in ((1, expert[:4]), (2, expert[4:6])):
        write_jsonl(layout.search(i) / "sft.jsonl", part)
        write_json(layout.search(i) / "summary.json", [])
    train_sft(str(base_model), expert[:2], layout.adapter(1), cfg.train)  # iteration 1's hand-on
    pipeline.sft_on_b(2)
    scope_note = " (iterations 1-2)" if scope == "all" else ""
    assert f"iteration 2: SFT on {rows} rows of B{scope_note}" in said
    log = json.loads((layout.iteration(2) / "sft_log.json").read_text())
    assert max(entry.get("step", 0) for entry in log) == steps
    assert (layout.adapter_sft(2) / "adapter_model.safetensors").is_file()


def test_a_branch_changing_the_scope_keeps_iteration_2s_search(tmp_path: Path) -> None:
    layout = RunLayout(tmp_path)
    kept = [layout.adapter(1), layout.adapter_sft(1), layout.eval(1), layout.search(2)]
    redo = [layout.adapter_sft(2), layout.eval_sft(2), layout.adapter(2), layout.eval(2)]
    for folder in (*kept, *redo, layout.search(3)):
        folder.mkdir(parents=True)
    stale = redone(layout, SCOPE)
    assert set(redo) <= set(stale) and layout.iteration(3) in stale
    assert not [p for p in stale if p in kept or p.is_relative_to(layout.iteration(1))]
    assert not stale_timing("iteration 2: search", SCOPE)
    assert stale_timing("iteration 2: SFT on B", SCOPE)
    assert stale_timing("iteration 3: search", SCOPE)
    # with the carry changed beside it, iteration 2's search goes too
    both = {**SCOPE, "loop.carry": ("after_dpo", "after_sft_on_b")}
    assert layout.iteration(2) in redone(layout, both)
    assert stale_timing("iteration 2: search", both)
