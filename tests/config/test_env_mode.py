"""env.mode: a config field the registry passes to engines with modes, a --mode option on run,
search and eval, and a one-line error for a mode an environment lacks (ALFWorld: AI2-THOR)."""

from __future__ import annotations

import pytest

from mctsep.cli.app import main
from mctsep.config import EnvConfig, RunConfig, apply_overrides, load_yaml, run_preset
from mctsep.config.loading import INTRODUCED
from mctsep.core.errors import EnvError, UserError
from mctsep.provenance import run_settings, search_settings


def test_the_mode_is_a_config_field_with_the_envs_default() -> None:
    assert EnvConfig().mode is None and "visual" in EnvConfig.model_fields["mode"].description
    assert EnvConfig(name="babyai", mode="visual").mode == "visual"
    cfg = apply_overrides(run_preset("cpu", "babyai"), ["env.mode=visual"])
    assert cfg.env.mode == "visual"
    assert EnvConfig(name="alfworld", mode="text").mode == "text"  # its one mode


def test_a_mode_the_environment_lacks_is_a_one_line_error_that_says_why(tmp_path) -> None:
    with pytest.raises(EnvError, match="AI2-THOR, which downloads its simulator at run time") \
            as info:
        EnvConfig(name="alfworld", mode="visual")
    assert "\n" not in str(info.value) and "it has text" in str(info.value)
    with pytest.raises(EnvError, match="the webshop environment has no visual mode"):
        EnvConfig(name="webshop", mode="visual")
    with pytest.raises(UserError, match="env.mode=colour: the babyai environment has no colour"):
        apply_overrides(run_preset("cpu", "babyai"), ["env.mode=colour"])
    (tmp_path / "c.yaml").write_text("env: {name: alfworld, mode: visual}\n")
    with pytest.raises(UserError, match=r"c.yaml: env.mode=visual.*AI2-THOR"):
        load_yaml(tmp_path / "c.yaml", RunConfig)


def test_the_mode_is_recorded_with_what_a_folder_holds() -> None:
    cfg = apply_overrides(run_preset("cpu", "babyai"), ["env.mode=visual"])
    assert search_settings(cfg, 10)["env"]["mode"] == "visual"
    assert run_settings(cfg)["env"]["mode"] == "visual"
    assert INTRODUCED["env.mode"] is None  # folders made before it: the default mode


@pytest.mark.parametrize("command", ["run", "search", "eval"])
def test_each_command_takes_mode_and_refuses_a_missing_one(command, tmp_path, capsys) -> None:
    code = main([command, "--out", str(tmp_path / "out"), "--env", "alfworld", "--mode",
                 "visual"])
    err = capsys.readouterr().err
    assert code == 2 and "AI2-THOR" in err and "no visual mode" in err
    assert not (tmp_path / "out").exists()
    assert main([command, "--help"]) == 0
    assert "--mode" in capsys.readouterr().out


def test_resume_refuses_a_new_mode(tmp_path, capsys) -> None:
    assert main(["run", "--resume", str(tmp_path), "--mode", "visual"]) == 2
    assert "--mode" in capsys.readouterr().err
