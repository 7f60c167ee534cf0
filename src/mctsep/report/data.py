"""Read a run folder into plain data for the report, tolerating a partial or damaged run.

A run is reported while it is still going (or after it was killed), so every file is optional:
what is missing becomes ``None`` and the page says so. A file that exists but does not parse is
also ``None``, with a line in ``Run.problems``, rather than an exception that would hide every
other section of the report.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mctsep.config import ConfigError
from mctsep.core.errors import EnvError
from mctsep.core.layout import RunLayout


@dataclass
class Stage:
    """One evaluated policy: the base model, iter_0 (after expert SFT), iter_i (after MCTS-EP)."""

    name: str
    label: str
    eval_path: Path
    report: dict[str, Any] | None


@dataclass
class Iteration:
    index: int
    root: Path
    sft_log: list[dict[str, Any]] | None = None
    dpo_log: list[dict[str, Any]] | None = None
    summary: list[dict[str, Any]] | None = None  # search/summary.json, one dict per task
    preference: dict[str, Any] | None = None
    trees: list[Path] = field(default_factory=list)
    b: int | None = None  # successful trajectories found by the search
    p: int | None = None  # preference pairs
    b_source: str = ""  # which file |B| and |P| were counted from
    sft_rows: int | None = None  # rows in search/sft.jsonl (or expert_sft.jsonl at iter_0)
    dpo_rows: int | None = None  # rows in search/dpo.jsonl
    expert_rows: int | None = None

    @property
    def name(self) -> str:
        return f"iter_{self.index}"


@dataclass
class Run:
    root: Path
    config_text: str | None
    stages: list[Stage]
    iterations: list[Iteration]
    problems: list[str] = field(default_factory=list)

    @property
    def env_name(self) -> str | None:
        """The environment named in config.yaml (``env: {name: ...}``, or a bare ``env: name``)."""
        try:
            data = yaml.safe_load(self.config_text or "") or {}
        except yaml.YAMLError:
            return None
        env = data.get("env") if isinstance(data, dict) else None
        if isinstance(env, dict):
            env = env.get("name", "alfworld")  # EnvConfig's default name
        return env if isinstance(env, str) else None

    def published(self) -> tuple[tuple[dict[str, Any], ...], str]:
        """The environment's published rows and their split, for comparisons (none if unknown)."""
        from mctsep.envs import registry

        if self.env_name is None:
            return (), ""
        try:
            spec = registry.get(self.env_name)
        except EnvError:
            return (), ""
        return spec.published, spec.published_split


def check_run_dir(root: Path) -> RunLayout:
    """The layout of ``root``, or a one-line ConfigError naming the path and the fix."""
    layout = RunLayout(root)
    if not root.exists():
        raise ConfigError(f"run folder not found: {root} (pass the --out folder of a run)")
    if not root.is_dir():
        raise ConfigError(f"{root} is a file, not a run folder: pass the --out folder of a run")
    if not (layout.config.exists() or layout.eval_base.exists() or layout.iterations()):
        raise ConfigError(
            f"{root} is not a run folder (no config.yaml, eval_base/ or iter_<i>/): "
            "pass the --out folder of a run"
        )
    return layout


def load_run(root: Path) -> Run:
    layout = check_run_dir(root)
    problems: list[str] = []

    def read_json(path: Path) -> Any:
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            problems.append(f"could not read {path.relative_to(root)}: {exc}")
            return None

    config_text = layout.config.read_text() if layout.config.is_file() else None
    stages = [Stage("base", "base", layout.eval_base / "eval.json", None)]
    for i in layout.iterations():
        label = f"iter_{i} (expert SFT)" if i == 0 else f"iter_{i}"
        stages.append(Stage(f"iter_{i}", label, layout.eval(i) / "eval.json", None))
    for stage in stages:
        report = _as(read_json(stage.eval_path), dict, stage.eval_path, root, problems)
        if report is not None and not (isinstance(report.get("overall"), dict)
                                       and isinstance(report.get("by_type"), dict)):
            problems.append(f"{stage.eval_path.relative_to(root)} has no 'overall' / 'by_type' "
                            "(not written by mctsep eval?): ignored")
            report = None
        stage.report = report

    iterations = []
    for i in layout.iterations():
        it = Iteration(i, layout.iteration(i))
        it.sft_log = _as(read_json(it.root / "sft_log.json"), list, it.root / "sft_log.json",
                         root, problems)
        it.dpo_log = _as(read_json(it.root / "dpo_log.json"), list, it.root / "dpo_log.json",
                         root, problems)
        it.preference = _as(read_json(it.root / "preference.json"), dict,
                            it.root / "preference.json", root, problems)
        search = layout.search(i)
        it.summary = _as(read_json(search / "summary.json"), list, search / "summary.json",
                         root, problems)
        it.trees = sorted((search / "trees").glob("*.json"))
        it.sft_rows = count_lines(search / "sft.jsonl")
        it.dpo_rows = count_lines(search / "dpo.jsonl")
        it.expert_rows = count_lines(it.root / "expert_sft.jsonl")
        if it.summary is not None:
            it.b = sum(int(t.get("trajectories", 0)) for t in it.summary)
            it.p = sum(int(t.get("pairs", 0)) for t in it.summary)
            it.b_source = "search/summary.json"
        else:
            traj = count_lines(search / "trajectories.jsonl")
            if traj is not None or it.dpo_rows is not None:
                it.b, it.p = traj, it.dpo_rows
                it.b_source = "search/trajectories.jsonl, search/dpo.jsonl"
        iterations.append(it)
    return Run(root, config_text, stages, iterations, problems)


def _as(value: Any, kind: type, path: Path, root: Path, problems: list[str]) -> Any:
    """``value`` if it has the expected JSON shape, else None and a problem line."""
    if value is None or isinstance(value, kind):
        return value
    problems.append(f"{path.relative_to(root)} is a JSON {type(value).__name__}, "
                    f"expected a {kind.__name__}: ignored")
    return None


def count_lines(path: Path) -> int | None:
    """Non-empty lines of a JSONL file, or None when it does not exist."""
    if not path.is_file():
        return None
    with path.open() as fh:
        return sum(1 for line in fh if line.strip())


def log_series(log: list[dict[str, Any]] | None, key: str) -> tuple[list[float], list[float]]:
    """(steps, values) of one metric in a TRL log_history; entries without it are skipped.

    The last entry of a log_history is the run summary (train_loss, train_runtime, no "loss"),
    and evaluation entries carry eval_* keys, so filtering by key keeps only training points.
    """
    steps: list[float] = []
    values: list[float] = []
    for n, entry in enumerate(log or []):
        if not isinstance(entry, dict):
            continue
        value = entry.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        step = entry.get("step")
        steps.append(float(step) if isinstance(step, int | float) else float(n))
        values.append(float(value))
    return steps, values
