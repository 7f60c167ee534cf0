"""`mctsep compare`: the paired table, markdown when piped, and one error line for bad input."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mctsep.cli.app import main
from tests.evaluate.test_paired import evaluation


def test_compare_prints_the_paired_table_and_the_counts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = evaluation(tmp_path / "a", {"g1": (0.5, False), "g2": (1.0, True)}, "reward")
    after = evaluation(tmp_path / "b", {"g1": (1.0, True), "g2": (1.0, True), "g3": (0.0, False)},
                       "reward")
    assert main(["compare", str(before), str(after), "--resamples", "500"]) == 0
    out = capsys.readouterr().out
    assert f"before: {before}\nafter:  {after}" in out and "over the 2 tasks both played" in out
    assert re.search(r"\| reward x 100 +\| +75\.0 \| +100\.0 \| +\+25\.0 \|", out)
    assert re.search(r"\| success +\| +0\.50 \| +1\.00 \| +\+0\.50 \|", out)
    assert "reward up on 1 tasks, down on 0, the same on 1" in out
    assert "left out: 0 tasks only before played, 1 only after" in out


def test_compare_of_a_folder_without_episodes_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = evaluation(tmp_path / "a", {"g1": (0.5, False)})
    assert main(["compare", str(before), str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "holds no episodes/" in err
