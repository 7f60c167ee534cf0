"""Reading dataset rows back."""

from __future__ import annotations

import gzip
from pathlib import Path

from mctsep.train.datasets import read_jsonl, write_jsonl


def test_jsonl_rows_read_back_plain_and_gzipped(tmp_path: Path) -> None:
    rows = [{"a": 1}, {"a": 2}]
    write_jsonl(tmp_path / "rows.jsonl", rows)
    assert read_jsonl(tmp_path / "rows.jsonl") == rows
    path = tmp_path / "rows.jsonl.gz"
    with gzip.open(path, "wt") as fh:
        fh.write('{"a": 1}\n\n{"a": 2}\n')  # blank lines are skipped
    assert read_jsonl(path) == rows
