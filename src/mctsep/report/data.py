"""Read a run folder into plain data for the report, tolerating a partial or damaged run.

A run is reported while it is still going (or after it was killed), so every file is optional:
what is missing becomes ``None`` and the page says so. A file that exists but does not parse is
also ``None``, with a line in ``Run.problems``, rather than an exception that would hide every
other section of the report.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from mctsep import reference
from mctsep.config import ConfigError
from mctsep.core.errors import EnvError
from mctsep.core.layout import RunLayout
from mctsep.evaluate.tables import metric_of

if TYPE_CHECKING:  # the registry is imported where a run's environment is looked up
    from mctsep.envs.registry import EnvSpec


@dataclass
class Stage:
    """One evaluated policy: the base model, iter_0 (after expert SFT), iter_i after SFT on B
    (``before_dpo``: the paper's "w/o DPO" ablation, where ``loop.eval_sft_on_b`` wrote it),
    iteration 1's DPO on P from the expert-SFT adapter (``without_b``: the paper's "w/o B"
    ablation, where ``loop.eval_without_b`` wrote it) and iter_i (after MCTS-EP).
    ``iteration`` is None for the base model."""

    name: str
    label: str
    eval_path: Path
    report: dict[str, Any] | None
    iteration: int | None = None
    before_dpo: bool = False
    without_b: bool = False
    carried_sft: bool = False  # loop.carry after_sft_on_b: from the previous SFT on B's adapter

    @property
    def metric(self) -> str:
        """The stage's headline, "success" or "reward" (``load_run`` fills in the fallback)."""
        return metric_of(self.report or {})

    @property
    def summary(self) -> str:
        """The stage as the run's summary table names it ("after expert SFT", ...): the demo's
        printed table and the report name it alike (``reference.stage_name``)."""
        return reference.stage_name(self.iteration, self.before_dpo, self.without_b,
                                    self.carried_sft)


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
class WithoutB:
    """The files of the "w/o B" ablation's DPO (``layout.without_b``), as an iteration's."""

    root: Path
    dpo_log: list[dict[str, Any]] | None = None
    preference: dict[str, Any] | None = None


@dataclass
class Run:
    root: Path
    config_text: str | None
    stages: list[Stage]
    iterations: list[Iteration]
    problems: list[str] = field(default_factory=list)
    without_b: WithoutB | None = None  # None: the run has no ablation/without_b/
    # the reference runs the demo evaluated beside its own stages (<run>/reference/<slug>/)
    references: list[ReferenceRun] = field(default_factory=list)

    def evaluated(self) -> list[Stage]:
        """The stages with an evaluation to show, in the run's order."""
        return [s for s in self.stages if s.report and s.report.get("overall")]

    @property
    def metric(self) -> str:
        """"reward" where an evaluated stage leads with the reward, else "success": one run
        plays one environment, so its plots and tables lead with one headline."""
        return "reward" if any(s.metric == "reward" for s in self.evaluated()) else "success"

    @cached_property
    def config(self) -> dict[str, Any]:
        """config.yaml as nested dicts; {} where it is missing, unreadable or not a mapping
        (the report reads any folder, so each setting it needs falls back to the schema's
        default)."""
        try:
            data = yaml.safe_load(self.config_text or "")
        except yaml.YAMLError:
            return {}
        return data if isinstance(data, dict) else {}

    @property
    def env_name(self) -> str | None:
        """The environment named in config.yaml (``env: {name: ...}``, or a bare ``env: name``)."""
        env = self.config.get("env")
        if isinstance(env, dict):
            env = env.get("name", "alfworld")  # EnvConfig's default name
        return env if isinstance(env, str) else None

    @property
    def carry(self) -> str:
        """The run's ``loop.carry``; the schema's default (``after_dpo``) where it is not given."""
        loop = self.config.get("loop")
        carry = loop.get("carry") if isinstance(loop, dict) else None
        return carry if isinstance(carry, str) else "after_dpo"

    def spec(self) -> EnvSpec | None:
        """The registered environment config.yaml names (None when it names none known here)."""
        from mctsep.envs import registry

        if self.env_name is None:
            return None
        try:
            return registry.get(self.env_name)
        except EnvError:
            return None

    def published(self) -> tuple[tuple[dict[str, Any], ...], str]:
        """The environment's published rows and their split, for comparisons (none if unknown)."""
        spec = self.spec()
        return ((), "") if spec is None else (spec.published, spec.published_split)


@dataclass
class ReferenceRun:
    """A committed reference run's adapters as ``mctsep demo`` evaluated them on its own tasks
    (``<demo>/reference/<slug>/``, a RunLayout read as any run's), with the label the demo's
    table gave its rows, so the report shows them as the demo printed them."""

    label: str  # "reference run (results/<date>-<env>-reference)", as reference.label_of
    run: Run

    @property
    def folder(self) -> str:
        """Its folder within the demo's, as the report names it."""
        return f"{reference.FOLDER}/{self.run.root.name}"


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


def stages_of(layout: RunLayout, carry: str = "after_dpo") -> list[Stage]:
    """Every stage in the order the loop evaluates them, reports not read yet; ``carry`` is the
    run's ``loop.carry``, which names where a later iteration started.

    An iteration's evaluation after SFT on B comes before its final one (after DPO) and is listed
    only where its eval.json exists: the loop writes it only with ``loop.eval_sft_on_b``, so a
    missing one is a choice, not a stage still to come. The "w/o B" ablation, evaluated after
    iteration 1, is listed just before iteration 1's "w/o DPO" (or its final stage), as the
    paper's ablation table orders them, and likewise only where its eval.json exists.
    """
    stages = [Stage("base", "base", layout.eval_base / "eval.json", None)]
    without_b = layout.eval_without_b / "eval.json"
    for i in layout.iterations():
        if i == 1 and without_b.exists():
            stages.append(Stage("without_b", "iter_1 after DPO on P only (w/o B)", without_b,
                                None, 1, without_b=True))
        carried = carry == "after_sft_on_b" and i > 1
        start = f" (from iter_{i - 1} after SFT on B)" if carried else ""
        sft = layout.eval_sft(i) / "eval.json"
        if i >= 1 and sft.exists():
            stages.append(Stage(f"iter_{i}_sft", f"iter_{i} after SFT on B (w/o DPO){start}", sft,
                                None, i, before_dpo=True, carried_sft=carried))
        label = f"iter_{i} (expert SFT)" if i == 0 else f"iter_{i}{start}"
        stages.append(Stage(f"iter_{i}", label, layout.eval(i) / "eval.json", None, i,
                            carried_sft=carried))
    return stages


def load_run(root: Path) -> Run:
    """Every stage and iteration of ``root``; unreadable files become None and a problem line."""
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
    run = Run(root, config_text, [], [], problems)
    run.stages = stages_of(layout, run.carry)
    spec = run.spec()
    default_metric = spec.metric if spec is not None else "success"
    for stage in run.stages:
        report = _as(read_json(stage.eval_path), dict, stage.eval_path, root, problems)
        stage.report = _eval_report(report, stage.eval_path, root, problems, default_metric)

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
    run.iterations = iterations
    if layout.without_b.is_dir():
        folder = layout.without_b
        run.without_b = WithoutB(
            folder,
            _as(read_json(folder / "dpo_log.json"), list, folder / "dpo_log.json", root,
                problems),
            _as(read_json(folder / "preference.json"), dict, folder / "preference.json", root,
                problems))
    run.references = references_of(run)
    return run


def references_of(run: Run) -> list[ReferenceRun]:
    """The reference runs the demo in ``run.root`` evaluated beside its own stages, by folder
    name; none where it has no ``reference/`` (a training run's, a demo's without one: their
    report is what it was). A folder with nothing unpacked yet is skipped; a damaged file in
    one is a problem line of the demo's, named by the reference's folder."""
    folder = run.root / reference.FOLDER
    if not folder.is_dir():
        return []
    found = []
    for sub in sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")):
        try:
            ref = load_run(sub)
        except ConfigError:  # no iter_<i>/ yet: the demo was stopped before unpacking it
            continue
        said = [(s.summary, s.report["meta"].get("stage")) for s in ref.stages if s.report]
        found.append(ReferenceRun(reference.recorded_label(sub.name, said, run.env_name), ref))
        run.problems += [f"{found[-1].folder}: {problem}" for problem in ref.problems]
    return found


def _eval_report(report: dict[str, Any] | None, path: Path, root: Path, problems: list[str],
                 default_metric: str) -> dict[str, Any] | None:
    """``report`` if it looks written by ``mctsep eval``, with the headline its tables lead with.

    A file written before meta carried the metric takes the environment's (``default_metric``)
    into its meta: every table and plot then reads the headline from the report alone, as
    evaluate/tables.py does, so a WebShop run evaluated before that change still leads with its
    reward. The meta is changed only where that changes the headline, so other files read as
    they were written.
    """
    if report is None:
        return None
    if not (isinstance(report.get("overall"), dict) and isinstance(report.get("by_type"), dict)):
        problems.append(f"{path.relative_to(root)} has no 'overall' / 'by_type' "
                        "(not written by mctsep eval?): ignored")
        return None
    meta = report.get("meta")
    report["meta"] = meta if isinstance(meta, dict) else {}
    if metric_of(report, default_metric) != metric_of(report):
        report["meta"] = {**report["meta"], "metric": default_metric}
    return report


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
