"""An output folder's settings and lock (core.folder), in process; the CLI's use of them is
probed in tests/reliability/."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mctsep.core.folder import FolderError, claim, difference, flatten


def test_settings_are_recorded_and_compared_by_dotted_key(tmp_path: Path) -> None:
    settings = {"search": {"width": 3, "exclude": ("help",)}, "env": {"name": "fake"}}
    with claim(tmp_path, "search", settings):
        pass
    recorded = json.loads((tmp_path / "settings.json").read_text())
    assert recorded == {"kind": "search", "settings": {"search.width": 3,
                                                       "search.exclude": ["help"],
                                                       "env.name": "fake"}}
    with claim(tmp_path, "search", settings):  # the same settings: resumed
        pass
    other = {**settings, "search": {"width": 5, "exclude": ("help",)}}
    with pytest.raises(FolderError, match=r"search.width=3 \(now 5\)"), \
            claim(tmp_path, "search", other):
        pass
    with pytest.raises(FolderError, match="`mctsep search`, not of `mctsep eval`"), \
            claim(tmp_path, "eval", settings):
        pass


def test_force_empties_the_folder_and_temporaries_are_cleaned(tmp_path: Path) -> None:
    with claim(tmp_path, "search", {"a": 1}):
        (tmp_path / "trees").mkdir()
        (tmp_path / "trees" / "t.json").write_text("{}")
    (tmp_path / "trees" / ".t.json.x1.tmp").write_text("half")
    (tmp_path / ".adapter.abc.tmp").mkdir()
    with claim(tmp_path, "search", {"a": 1}):
        assert not (tmp_path / "trees" / ".t.json.x1.tmp").exists()
        assert not (tmp_path / ".adapter.abc.tmp").exists()
        assert (tmp_path / "trees" / "t.json").exists()
    with claim(tmp_path, "search", {"a": 2}, force=True):
        assert not (tmp_path / "trees").exists()
    assert json.loads((tmp_path / "settings.json").read_text())["settings"] == {"a": 2}


def test_a_key_added_since_takes_the_value_it_implied() -> None:
    old = flatten({"search": {"width": 3}})  # recorded before search.pair_rule existed
    implied = {"search.pair_rule": "paper"}
    assert difference(old, {"search.width": 3, "search.pair_rule": "paper"}, implied) == []
    assert difference(old, {"search.width": 3, "search.pair_rule": "comparable"}, implied) == [
        'search.pair_rule="paper" (now "comparable")']


def test_a_run_config_written_before_a_key_existed_loads_its_old_meaning(tmp_path: Path) -> None:
    import yaml

    from mctsep.config import RunConfig
    from mctsep.pipeline import load_config

    data = RunConfig().model_dump(mode="json")
    del data["policy"]["action_score"]
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(data))
    assert load_config(tmp_path).policy.action_score == "mean"
    assert RunConfig().policy.action_score == "sum"  # a new run gets the new score
