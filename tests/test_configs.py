"""The shipped configs load: a renamed or misspelt key fails here, not an hour into a run."""

from __future__ import annotations

from pathlib import Path

import pytest

from mctsep.config import RunConfig, load_yaml

CONFIGS = sorted((Path(__file__).parents[1] / "configs").glob("*.yaml"))


def test_there_are_configs() -> None:
    assert CONFIGS


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_config_loads(path: Path) -> None:
    cfg = load_yaml(path, RunConfig)  # ConfigError names a key the schema does not have
    assert isinstance(cfg, RunConfig) and cfg.model_fields_set
