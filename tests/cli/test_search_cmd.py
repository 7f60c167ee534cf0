"""`mctsep search` options: the stratified sample, search overrides, and bad input."""

from __future__ import annotations

import json
from pathlib import Path

from mctsep.cli.app import main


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
    assert "--sample 'random': choose 'first' or 'stratified'" in capsys.readouterr().err
    assert main([*common, "--dtype", "fp8"]) == 2
    err = capsys.readouterr().err
    assert "bad config key 'policy.dtype'" in err and "'float16'" in err
    assert not (tmp_path / "out").exists()
