"""What a new user trying to break mctsep meets: every bad input ends as one line on stderr with
exit code 2, a check that finds a failure exits 1, and the expensive part never starts first.

Each probe runs the real command line in a subprocess (``tests.reliability.harness.mctsep``),
on the door world of tests/search/fakes.py and a tiny random model, so a probe costs a second
or two. The issue that asked for them (#15) lists where each one used to fail.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from filelock import FileLock

from tests.reliability.harness import ROOT, error_lines, mctsep

pytestmark = pytest.mark.slow

TINY_SEARCH = ["--env", "fake", "--preset", "tiny", "--set", "search.use_critic=false"]


def one_error(result: subprocess.CompletedProcess, rc: int, *fragments: str) -> str:
    """Assert ``result`` exited ``rc`` with exactly one 'error:' line holding ``fragments``,
    and no traceback."""
    lines = error_lines(result)
    assert result.returncode == rc, (result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
    assert len(lines) == 1, result.stderr[-2000:]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def searched(base_model: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished tiny search of two tasks."""
    out = tmp_path_factory.mktemp("probe") / "search"
    result = mctsep("search", "--out", str(out), "--tasks", "2", "--model", str(base_model),
                    *TINY_SEARCH)
    assert result.returncode == 0, result.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def adapter(base_model: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A LoRA adapter of the tiny model (untrained: only its files matter here)."""
    from peft import LoraConfig, get_peft_model
    from transformers import AutoModelForCausalLM

    out = tmp_path_factory.mktemp("probe") / "adapter"
    model = AutoModelForCausalLM.from_pretrained(base_model)
    get_peft_model(model, LoraConfig(r=2, target_modules=["q_proj", "v_proj"])).save_pretrained(
        out)
    return out


# -- 1. exit codes ------------------------------------------------------------------------------


@pytest.mark.parametrize(("args", "fragment"), [
    (["search", "--bogus"], "No such option: --bogus"),
    (["search", "--out", "x", "--tasks", "abc"], "Invalid value for '--tasks'"),
    (["search"], "Missing option '--out'"),
    (["search", "--out", "x", "--tasks", "-1"], "'--tasks'"),
    (["eval", "--out", "x", "--limit", "-1"], "'--limit'"),
    (["eval", "--out", "x", "--max-steps", "0"], "'--max-steps'"),
    (["run", "--out", "x", "--iterations", "-1"], "'--iterations'"),
    (["run", "--out", "x", "--set", "search.width=0"], "search.width"),
    (["run", "--out", "x", "--set", "search.simulations=0"], "search.simulations"),
    (["run", "--out", "x", "--set", "search.bogus=1"], "search.bogus"),
    (["search", "--out", "x", "--preset", "tiny", "--config", "configs/alfworld_cpu.yaml"],
     "choose one"),
    (["run", "--resume", "x", "--force"], "choose one"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_usage_and_validation_errors_are_one_line_rc_2(args: list[str], fragment: str,
                                                       tmp_path: Path) -> None:
    if args[0] == "run" and args[1] == "--resume":
        (tmp_path / "x").mkdir()
        (tmp_path / "x" / "config.yaml").write_text("{}\n")
    args = [str(tmp_path / a) if a == "x" else a for a in args]
    one_error(mctsep(*args), 2, fragment)


def test_bare_mctsep_prints_the_help_and_exits_2() -> None:
    result = mctsep()
    assert result.returncode == 2
    assert "Usage" in result.stdout + result.stderr and "Traceback" not in result.stderr


def test_verify_exits_1_when_a_trajectory_does_not_win(searched: Path, tmp_path: Path) -> None:
    row = json.loads((searched / "trajectories.jsonl").read_text().splitlines()[0]) if (
        searched / "trajectories.jsonl").read_text().strip() else None
    task = row["task"] if row else {"id": "fake/train/door-0", "goal": "open the door",
                                    "task_type": "Pick&Place", "source": "fake", "env": "fake"}
    (tmp_path / "trajectories.jsonl").write_text(
        json.dumps({"task": task, "actions": ["go a", "take key", "open door"]}) + "\n"
        + json.dumps({"task": task, "actions": ["go b"]}) + "\n")
    result = mctsep("verify", str(tmp_path))
    assert result.returncode == 1, result.stderr[-2000:]
    assert "1 / 2 trajectories reach won" in result.stdout


def test_envs_expert_exits_1_when_a_plan_does_not_win() -> None:
    assert mctsep("envs", "expert", "--env", "fake", "--split", "test").returncode == 0
    result = mctsep("envs", "expert", "--env", "fake_lost", "--split", "test")
    assert result.returncode == 1 and "failed" in result.stdout


# -- 3. a folder knows what made it -------------------------------------------------------------


def test_a_search_folder_refuses_other_settings_until_forced(
    searched: Path, base_model: Path, tmp_path: Path
) -> None:
    out = tmp_path / "search"
    shutil.copytree(searched, out)
    paper = ["search", "--out", str(out), "--tasks", "2", "--model", str(base_model),
             "--env", "fake", "--preset", "paper", "--set", "search.use_critic=false"]
    line = one_error(mctsep(*paper), 2, "was made with", "--force")
    assert "env.max_steps=8 (now 50)" in line  # the first differing key: tiny's moves cap
    trees = {p.name: p.read_bytes() for p in (out / "trees").iterdir()}
    assert trees == {p.name: p.read_bytes() for p in (searched / "trees").iterdir()}

    # the same settings with more tasks extend the folder
    more = mctsep("search", "--out", str(out), "--tasks", "3", "--model", str(base_model),
                  *TINY_SEARCH)
    assert more.returncode == 0, more.stderr[-2000:]
    assert len(list((out / "trees").iterdir())) == 3

    forced = mctsep(*paper, "--force")
    assert forced.returncode == 0, forced.stderr[-2000:]
    settings = json.loads((out / "settings.json").read_text())["settings"]
    assert settings["search.max_depth"] == 10 and len(list((out / "trees").iterdir())) == 2


def test_an_eval_folder_refuses_another_adapter(base_model: Path, adapter: Path,
                                                tmp_path: Path) -> None:
    out = tmp_path / "eval"
    base = ["eval", "--out", str(out), "--env", "fake", "--limit", "1", "--max-steps", "3",
            "--model", str(base_model)]
    assert mctsep(*base).returncode == 0
    episodes = sorted((out / "episodes").iterdir())
    one_error(mctsep(*base, "--adapter", str(adapter)), 2, "policy.weights.adapter", "--force")
    assert sorted((out / "episodes").iterdir()) == episodes


def test_a_second_writer_is_refused_while_the_first_holds_the_folder(
    base_model: Path, tmp_path: Path
) -> None:
    out = tmp_path / "search"
    out.mkdir()
    (out / ".lock.owner").write_text(json.dumps({"pid": 4242, "host": "elsewhere"}))
    with FileLock(str(out / ".lock")):  # what a running `mctsep search` holds
        result = mctsep("search", "--out", str(out), "--tasks", "1", "--model",
                        str(base_model), *TINY_SEARCH)
    one_error(result, 2, "is being written by process 4242 on elsewhere")
    assert not (out / "trees").exists()


def test_a_stale_lock_of_a_killed_writer_does_not_block(base_model: Path, tmp_path: Path) -> None:
    out = tmp_path / "search"
    out.mkdir()
    (out / ".lock").write_text("")  # left by a killed process: the kernel lock died with it
    (out / ".lock.owner").write_text(json.dumps({"pid": 4242, "host": "elsewhere"}))
    result = mctsep("search", "--out", str(out), "--tasks", "1", "--model", str(base_model),
                    *TINY_SEARCH)
    assert result.returncode == 0, result.stderr[-2000:]
    assert not (out / ".lock.owner").exists()


def test_a_run_that_fails_validation_leaves_no_folder_behind(base_model: Path,
                                                             tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = mctsep("run", "--out", str(out), "--env", "fake", "--model", str(base_model),
                    "--set", "loop.eval_split=nope")
    one_error(result, 2, "loop.eval_split=nope", "train, test")
    assert not (out / "config.yaml").exists() and not (out / "settings.json").exists()


# -- 4. counts ----------------------------------------------------------------------------------


def test_a_cap_shorter_than_the_walkthroughs_fails_before_the_base_evaluation(
    base_model: Path, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    result = mctsep("run", "--out", str(out), "--env", "fake", "--model", str(base_model),
                    "--preset", "tiny", "--set", "env.max_steps=2")
    one_error(result, 2, "env.max_steps=2", "longest has 3 steps", "raise env.max_steps")
    assert not (out / "eval_base").exists()
    assert not (out / "iter_0" / "expert_sft.jsonl").exists()  # no empty file to reuse


# -- 5. before the expensive part ---------------------------------------------------------------


@pytest.mark.parametrize("command", ["search", "eval", "run"])
def test_an_out_that_cannot_be_written_fails_before_the_model_loads(
    command: str, base_model: Path, tmp_path: Path
) -> None:
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    for out, fragment in ((afile, "is a file"), (afile / "sub", "cannot be created")):
        result = mctsep(command, "--out", str(out), "--env", "fake", "--model",
                        str(base_model))
        one_error(result, 2, str(out), fragment)
        assert "Loading weights" not in result.stderr


def test_audit_checks_preference_and_out_before_auditing(tmp_path: Path) -> None:
    pairs = tmp_path / "dpo.jsonl"
    pairs.write_text(json.dumps({"task": "t", "actions": [], "chosen": [], "rejected": []}) + "\n")
    one_error(mctsep("audit", str(pairs), "--preference", str(tmp_path / "missing.json")), 2,
              "missing.json not found")
    one_error(mctsep("audit", str(pairs), "--out", str(tmp_path)), 2, "is a folder")


@pytest.mark.parametrize("command", ["verify", "audit"])
def test_a_broken_jsonl_line_names_file_and_line(command: str, tmp_path: Path) -> None:
    name = "trajectories.jsonl" if command == "verify" else "dpo.jsonl"
    good = {"task": {"id": "fake/train/door-0", "goal": "g", "task_type": "Pick&Place",
                     "source": "fake", "env": "fake"}, "actions": ["look"], "chosen": [],
            "rejected": []}
    (tmp_path / name).write_text(json.dumps(good) + "\n" + '{"task": {"id": "trunc\n')
    target = tmp_path if command == "verify" else tmp_path / name
    one_error(mctsep(command, str(target)), 2, f"{name}:2: not a JSON line")


def test_a_config_that_is_not_utf8(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"search:\n  width: \xff\xfe\n")
    one_error(mctsep("config", "--config", str(bad)), 2, "is not UTF-8")


def test_a_game_file_holding_null(alfworld_data: Path, tmp_path: Path) -> None:
    split = alfworld_data / "json_2.1.1" / "valid_seen"
    task = next(p for p in sorted(split.iterdir()) if p.is_dir())
    trial = next(p for p in sorted(task.iterdir()) if p.is_dir())
    copy = tmp_path / "data" / "json_2.1.1" / "valid_seen" / task.name / trial.name
    shutil.copytree(trial, copy)
    (copy / "game.tw-pddl").write_text("null")
    result = mctsep("envs", "expert", "--data", str(tmp_path / "data"), "--split", "valid_seen")
    one_error(result, 2, "corrupt game file", "re-unpack")


def _eval_with(adapter: Path, base_model: Path, tmp_path: Path) -> subprocess.CompletedProcess:
    return mctsep("eval", "--out", str(tmp_path / "eval"), "--env", "fake", "--limit", "1",
                  "--max-steps", "2", "--model", str(base_model), "--adapter", str(adapter))


def test_a_corrupt_adapter_config(adapter: Path, base_model: Path, tmp_path: Path) -> None:
    broken = tmp_path / "adapter"
    shutil.copytree(adapter, broken)
    (broken / "adapter_config.json").write_text('{"r": 2, "target_')
    one_error(_eval_with(broken, base_model, tmp_path), 2, "adapter_config.json", "not JSON")
    assert not list((tmp_path / "eval").glob("episodes/*"))


def test_corrupt_adapter_weights(adapter: Path, base_model: Path, tmp_path: Path) -> None:
    broken = tmp_path / "adapter"
    shutil.copytree(adapter, broken)
    weights = broken / "adapter_model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    one_error(_eval_with(broken, base_model, tmp_path), 2, "adapter_model.safetensors",
              "not a readable safetensors file")


def test_a_model_config_with_a_wrong_typed_field(base_model: Path, tmp_path: Path) -> None:
    model = tmp_path / "model"
    shutil.copytree(base_model, model)
    config = json.loads((model / "config.json").read_text())
    config["num_hidden_layers"] = "two"
    (model / "config.json").write_text(json.dumps(config))
    result = mctsep("eval", "--out", str(tmp_path / "eval"), "--env", "fake", "--limit", "1",
                    "--model", str(model))
    one_error(result, 2, "config.json does not load", "num_hidden_layers")


def test_a_truncated_tree_file(searched: Path, base_model: Path, tmp_path: Path) -> None:
    out = tmp_path / "search"
    shutil.copytree(searched, out)
    tree = sorted((out / "trees").iterdir())[0]
    tree.write_bytes(tree.read_bytes()[:200])
    result = mctsep("search", "--out", str(out), "--tasks", "2", "--model", str(base_model),
                    *TINY_SEARCH)
    one_error(result, 2, tree.name, "not JSON", "search the task again")


# -- 6. offline flags ---------------------------------------------------------------------------


def test_hub_offline_holds_even_when_the_hub_was_imported_first() -> None:
    code = ("import os, huggingface_hub.constants as c; import mctsep; "
            "print(c.HF_HUB_OFFLINE, os.environ['RAY_USAGE_STATS_ENABLED'])")
    env = {k: v for k, v in os.environ.items() if k not in ("HF_HUB_OFFLINE",
                                                            "RAY_USAGE_STATS_ENABLED")}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["True", "0"]
