"""The shipped configs load: a renamed or misspelt key fails here, not an hour into a run."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from mctsep.config import RunConfig, load_yaml

CONFIGS = sorted((Path(__file__).parents[1] / "configs").glob("*.yaml"))


def test_there_are_configs() -> None:
    assert CONFIGS


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_config_loads(path: Path) -> None:
    cfg = load_yaml(path, RunConfig)  # ConfigError names a key the schema does not have
    assert isinstance(cfg, RunConfig) and cfg.model_fields_set


RUN_CONFIGS = sorted((Path(__file__).parents[1] / "results").glob("*/*/config.yaml"))


@pytest.mark.parametrize("path", RUN_CONFIGS, ids=lambda p: f"{p.parts[-3]}/{p.parts[-2]}")
def test_archived_run_configs_still_load(path: Path) -> None:
    """Run folders written before the HF knobs moved into policy.hf resume unchanged."""
    from mctsep.pipeline import load_config

    cfg = load_config(path.parent)
    assert cfg.policy.hf.scoring in ("packed", "batched")
    written = yaml.safe_load(path.read_text()).get("search", {})
    if "max_steps" in written:  # search.max_steps was renamed max_moves
        assert cfg.search.max_moves == written["max_steps"]
    if "pair_rule" not in written:  # written before the rule existed: P was the paper's
        assert cfg.search.pair_rule == "paper"


def test_moved_keys_are_read_in_their_new_place_and_set_by_old_name() -> None:
    from mctsep.config import PolicyConfig, RunConfig, apply_overrides

    assert PolicyConfig.model_validate({"scoring": "batched"}).hf.scoring == "batched"
    cfg = apply_overrides(RunConfig(), ["policy.cache_mb=100", "search.width=5"])
    assert cfg.policy.hf.cache_mb == 100 and cfg.search.width == 5
    assert apply_overrides(RunConfig(), ["search.max_steps=7"]).search.max_moves == 7
    assert "max_steps" not in RunConfig().model_dump()["search"]


def test_set_names_a_bad_key_or_value_in_one_line() -> None:
    from mctsep.config import ConfigError, RunConfig, apply_overrides

    with pytest.raises(ConfigError, match="search.widht: no such key"):
        apply_overrides(RunConfig(), ["search.widht=5"])
    with pytest.raises(ConfigError, match="bad config key 'search.width'"):
        apply_overrides(RunConfig(), ["search.width=0"])
    with pytest.raises(ConfigError, match="write key.path=value"):
        apply_overrides(RunConfig(), ["search.width"])
