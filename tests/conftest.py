"""Shared fixtures. ALFWorld tests run on the real games under $ALFWORLD_DATA.

Without the data they skip on a developer's machine, but fail where MCTSEP_REQUIRE_ALFWORLD=1
(CI sets it), so a CI run can never pass by skipping the real-engine tests.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def alfworld_data() -> Path:
    raw = os.environ.get("ALFWORLD_DATA")
    if raw and (Path(raw) / "json_2.1.1").is_dir():
        return Path(raw)
    msg = "ALFWORLD_DATA is not set to an unpacked ALFWorld folder (./dev.sh test sets it)"
    if os.environ.get("MCTSEP_REQUIRE_ALFWORLD") == "1":
        pytest.fail(msg)
    pytest.skip(msg)


@pytest.fixture(scope="session")
def alfworld_tasks(alfworld_data: Path):
    from mctsep.envs.alfworld import AlfworldTasks

    return AlfworldTasks(alfworld_data)


@pytest.fixture(scope="session")
def alfworld_env():
    """One engine for the session: loading the engine library is the expensive part."""
    from mctsep.envs.alfworld import AlfworldEnv

    return AlfworldEnv()
