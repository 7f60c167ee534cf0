"""One synthetic run, rendered once per test session (drawing the plots is the slow part)."""

from __future__ import annotations

from pathlib import Path

import pytest

from mctsep.report import build_report
from tests.report.runs import full_run


@pytest.fixture(scope="session")
def built_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = full_run(tmp_path_factory.mktemp("report") / "run")
    build_report(root)
    return root
