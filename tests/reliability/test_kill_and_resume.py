"""``mctsep run`` killed (SIGKILL) at every stage boundary and inside every stage, resumed each
time, ends with the folder an uninterrupted run writes: trees, B, P, evaluations, adapters.

One chain: the first process is killed at the first point, its resume at the second, and so on;
each kill must really happen (rc -9), so every point is proven reachable and survivable. The
run is tiny (the door world of tests/search/fakes.py, a random two-layer model taught quickly)
but runs every stage for real, DPO on non-empty pairs included.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from mctsep.core.folder import is_temporary
from mctsep.core.layout import RunLayout
from tests.reliability.harness import content, mctsep

pytestmark = pytest.mark.slow

# In the order one run reaches them (core.failpoints names them).
KILL_POINTS = [
    "stage.expert_rows.done",
    "eval.episode",  # inside the base evaluation
    "stage.eval_base.done",
    "adapter.staged",  # expert SFT: complete in a temporary folder, not yet renamed
    "adapter.saved",  # expert SFT: in .adapter.pending, no sft_log.json yet
    "adapter.logs",
    "stage.expert_sft.done",
    "eval.episode",  # inside the evaluation after expert SFT
    "stage.iter_0_eval.done",
    "collect.task",  # inside the search: one task's tree written
    "stage.search_1.done",
    "adapter.staged",  # SFT on B
    "adapter.saved",
    "adapter.logs",
    "stage.sft_1.done",
    "adapter.staged",  # DPO on P
    "adapter.saved",  # the adapter exists, dpo_log.json and preference.json do not
    "adapter.logs",
    "stage.dpo_1.done",
    "eval.episode",  # inside the last evaluation
    "stage.iter_1_eval.done",  # before the report
]


def run_args(model: Path) -> list[str]:
    return ["--env", "fake", "--preset", "tiny", "--model", str(model), "--iterations", "1",
            "--set", "env.max_steps=8", "--set", "search.max_moves=6",
            "--set", "search.simulations=6", "--set", "search.width=3",
            "--set", "search.use_critic=false", "--set", "loop.expert_tasks=2",
            "--set", "loop.search_tasks=3", "--set", "loop.eval_limit=2",
            "--set", "loop.heldout_fraction=0.34",
            # a random model learns the door world's three moves in three steps at this rate,
            # so the search finds wins and DPO trains on real pairs; under the summed score the
            # tiny model's prior favours the one-token "look" and the search never reaches the
            # key (P empty), and scoring is not what this test is about
            "--set", "train.max_steps=3", "--set", "train.learning_rate=0.005",
            "--set", "policy.action_score=mean", "--set", "train.checkpoint_steps=2"]


def test_a_run_killed_at_every_point_resumes_to_the_uninterrupted_folder(
    base_model: Path, tmp_path: Path
) -> None:
    whole = tmp_path / "whole"
    done = mctsep("run", "--out", str(whole), *run_args(base_model))
    assert done.returncode == 0, done.stderr[-3000:]
    layout = RunLayout(whole)
    assert (layout.iteration(1) / "preference.json").exists()  # DPO really trained
    assert (layout.iteration(1) / "dpo_log.json").exists()

    killed = tmp_path / "killed"
    for n, point in enumerate(KILL_POINTS):
        args = ["--out", str(killed), *run_args(base_model)] if n == 0 else ["--resume",
                                                                               str(killed)]
        result = mctsep("run", *args, kill_at=point)
        assert result.returncode == -signal.SIGKILL, (
            f"kill #{n} at {point}: the process ended with rc {result.returncode} instead of "
            f"being killed there\n{result.stderr[-3000:]}")
    last = mctsep("run", "--resume", str(killed))
    assert last.returncode == 0, last.stderr[-3000:]

    left = [p for p in killed.rglob("*") if is_temporary(p) or p.name.endswith(".pending")]
    assert not left, f"temporaries left behind: {left}"
    assert content(killed) == content(whole)  # dpo_log.json and preference.json included
    assert (killed / "report.html").exists()

    from mctsep.policy.backends.hf.loading import load_model

    resumed = RunLayout(killed)
    for adapter in (resumed.adapter(0), resumed.adapter_sft(1), resumed.adapter(1)):
        assert load_model(base_model, adapter).adapter == adapter

