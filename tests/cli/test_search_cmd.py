"""`mctsep search` options: the stratified sample, search overrides, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

from mctsep.cli.app import main
from mctsep.search.tree import Tree


def test_stratified_sample_spreads_the_tasks_over_types(base_model: Path, tmp_path: Path) -> None:
    args = ["search", "--env", "generated", "--split", "train", "--tasks", "3", "--sample",
            "stratified", "--preset", "tiny", "--set", "search.max_moves=1",
            "--set", "search.prior_temperature=5",
            "--model", str(base_model), "--out", str(tmp_path)]
    assert main(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len({row["task_type"] for row in summary}) == 3


def test_bad_sample_and_dtype_are_one_line_errors(base_model: Path, tmp_path: Path, capsys):
    common = ["search", "--env", "generated", "--tasks", "1", "--model", str(base_model),
              "--out", str(tmp_path / "out")]
    assert main([*common, "--sample", "random"]) == 2
    assert "--sample 'random': choose 'first', 'stratified' or 'uniform'" in capsys.readouterr().err
    assert main([*common, "--dtype", "fp8"]) == 2
    err = capsys.readouterr().err
    assert "bad config key 'policy.dtype'" in err and "'float16'" in err
    assert not (tmp_path / "out").exists()


def test_batch_tasks_writes_the_trees_and_rows_of_a_one_by_one_search(
    base_model: Path, tmp_path: Path
) -> None:
    common = ["search", "--env", "generated", "--split", "train", "--tasks", "3", "--preset",
              "tiny", "--set", "search.max_moves=3", "--set", "search.prior_temperature=5",
              "--model", str(base_model), "--dtype", "float32"]
    assert main([*common, "--out", str(tmp_path / "one")]) == 0
    assert main([*common, "--batch-tasks", "3", "--out", str(tmp_path / "three")]) == 0

    def trees(out: Path) -> dict[str, str]:
        # the trees share one prompt cache in lockstep: priors agree to float32 rounding
        return {p.name: Tree.load(p).decisions() for p in sorted((out / "trees").iterdir())}

    assert trees(tmp_path / "three") == trees(tmp_path / "one") != {}
    for rows in ("sft.jsonl", "dpo.jsonl"):
        assert (tmp_path / "three" / rows).read_text() == (tmp_path / "one" / rows).read_text()


def test_task_picks_tasks_by_id_and_names_an_unknown_one(
    base_model: Path, tmp_path: Path, capsys
) -> None:
    from mctsep.envs import registry

    pool = registry.task_source("generated", None).tasks("train")
    wanted = [pool[4].id, pool[1].id]
    common = ["search", "--env", "generated", "--split", "train", "--preset", "tiny",
              "--set", "search.max_moves=1", "--model", str(base_model)]
    assert main([*common, "--task", wanted[0], "--task", wanted[1], "--task", wanted[0],
                 "--out", str(tmp_path / "two")]) == 0
    summary = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert sorted(row["task"] for row in summary) == sorted(wanted)
    assert main([*common, "--task", "generated:nope", "--out", str(tmp_path / "bad")]) == 2
    assert "--task generated:nope: no such task in split 'train'" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
