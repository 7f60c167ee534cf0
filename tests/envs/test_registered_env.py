"""An environment that lives in tests/ registers itself and runs through ``mctsep run``.

Why: the registry's promise is that a new environment is one package plus one ``register``
call. The fake door world (tests/search/fakes.py) registers as ``fake`` and nothing in src/
names it; this test searches it, trains on it with a tiny model and evaluates it end to end.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import tests.search.fakes  # noqa: F401  (registers the 'fake' environment)
from mctsep.cli.app import main
from mctsep.core.layout import RunLayout
from mctsep.envs import registry

pytestmark = pytest.mark.slow


def test_a_test_environment_runs_through_mctsep_run(base_model: Path, tmp_path: Path) -> None:
    assert "fake" in registry.names()
    root = tmp_path / "run"
    args = ["run", "--out", str(root), "--env", "fake", "--preset", "tiny",
            "--model", str(base_model), "--iterations", "1",
            "--set", "env.max_steps=6", "--set", "search.max_steps=3",
            "--set", "search.use_critic=false", "--set", "loop.expert_tasks=2",
            "--set", "loop.search_tasks=2", "--set", "loop.eval_limit=2",
            "--set", "loop.heldout_fraction=0.5", "--set", "train.max_steps=1"]
    assert main(args) == 0
    layout = RunLayout(root)
    assert (layout.adapter(0) / "adapter_model.safetensors").exists()
    assert (layout.adapter(1) / "adapter_model.safetensors").exists()
    trees = sorted((layout.search(1) / "trees").glob("*.json"))
    assert len(trees) == 2 and all(t.name.startswith("fake__train__door-") for t in trees)
    report = json.loads((layout.eval(1) / "eval.json").read_text())
    assert report["meta"]["env"] == "fake" and report["overall"]["tasks"] == 2
    assert report["columns"] == ["Pick&Place", "Heat&Place"]  # the env's own report columns
    assert (root / "report.html").exists()


def test_an_unknown_environment_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    assert main(["run", "--out", str(tmp_path / "r"), "--env", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown environment 'nope'" in err and "alfworld" in err
