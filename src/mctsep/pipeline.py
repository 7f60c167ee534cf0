"""Algorithm 1 of the paper, as a resumable pipeline of stages over a run directory.

    base eval -> phase 1: SFT on D_expert -> eval   (or phase 1 adopted from another run)
    for i in 1..T: MCTS with pi_{i-1} -> SFT on B -> DPO on P -> eval

and, where the config asks, the paper's ablations from the same data: an evaluation after SFT on
B, before DPO ("w/o DPO", ``loop.eval_sft_on_b``), and after iteration 1 a DPO on its P from
the expert-SFT adapter, skipping SFT on B ("w/o B", ``loop.eval_without_b``).

Each stage reads the files of earlier stages and writes its own (``layout.RunLayout``); a stage
whose final file exists is skipped, and the long stages (search, evaluation) resume per task,
so ``mctsep run --resume DIR`` continues a killed run without redoing finished work.

A training stage writes its adapter to ``.<name>.pending`` (atomically), then its logs and
metrics, and renames the adapter into place last: the final name is the stage's marker. A
pending adapter found on resume is complete, so only the files after it are written again.
"""

from __future__ import annotations

import gc
import hashlib
import json
import shutil
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import yaml

from mctsep.archive import pack, round_adapter
from mctsep.config import DEFAULT_MODEL, ConfigError, PolicyConfig, RunConfig, TrainConfig
from mctsep.core import failpoints
from mctsep.core.atomic import atomic_open, write_json
from mctsep.core.errors import TrainError
from mctsep.core.frames import FrameStore
from mctsep.core.layout import RunLayout
from mctsep.core.memory import release_memory
from mctsep.core.sampling import draw, stratified
from mctsep.envs import registry
from mctsep.envs.base import Env, Task
from mctsep.envs.registry import make_env, task_source
from mctsep.train.datasets import read_jsonl, sft_rows, write_jsonl
from mctsep.train.expert import expert_data

Say = Callable[[str], None]


@dataclass(frozen=True)
class PlannedStage:
    """One stage of a run: its name (``timings.json``'s key), the work, the files of earlier
    stages it reads (checked when ``--only`` runs it out of order), and those of its outputs
    later stages read (so that a refusal names the stage to add)."""

    name: str
    work: Callable[..., Any]
    args: tuple[Any, ...] = ()
    needs: tuple[Path, ...] = ()
    writes: tuple[Path, ...] = ()


def save_config(cfg: RunConfig, layout: RunLayout) -> None:
    with atomic_open(layout.config) as fh:
        yaml.safe_dump(cfg.model_dump(mode="json"), fh, sort_keys=False)


def load_config(root: Path) -> RunConfig:
    """A run folder's config.yaml (older folders' renamed keys are read as the new ones)."""
    from mctsep.config.loading import read_yaml, validate, with_introduced

    path = RunLayout(root).config
    if not path.exists():
        raise ConfigError(f"{path} not found: --resume needs a folder made by `mctsep run`")
    return validate(RunConfig, with_introduced(read_yaml(path)), str(path))


class Pipeline:
    """The stages of one run. ``say`` reports progress lines; long stages draw their own bars."""

    def __init__(
        self,
        cfg: RunConfig,
        root: Path,
        say: Say = print,
        bars: Any = None,
        policy_factory: Callable[[Path | None], Any] | None = None,
        archive: Path | None = None,
        imitation_from: Path | None = None,
        pack_every: float | None = None,
    ) -> None:
        self.cfg = cfg
        # Another run whose phase 1 this one takes instead of running its own (mctsep.adopt);
        # a resumed run finds it recorded in its adopted.json.
        self.imitation_from = imitation_from
        # Packed after every stage (mctsep.archive): a run that outlives a session is committed
        # from there and continued on another machine with `mctsep run --resume ARCHIVE`.
        self.archive = archive
        # Seconds between packs inside a long stage (a search or an evaluation, packed as its
        # trees and episodes finish); None: after each stage only. Why: a machine can be gone
        # mid-stage, and what was packed (and committed) is what a fresh machine resumes from.
        self.pack_every = pack_every
        self._packed_at = time.monotonic()
        # Builds the acting policy from an adapter folder; None: the HF model of cfg.policy.
        # Tests inject scripted policies here to exercise the stages around real training.
        self.policy_factory = policy_factory
        self.layout = RunLayout(root)
        self.say = say
        self.bars = bars  # a rich Progress (or None) shared by the long stages
        self.source = task_source(cfg.env.name, cfg.env.data_path)
        self._env: Env | None = None
        from mctsep.policy.factory import model_path

        self.base_model = str(model_path(cfg.policy))  # what every training stage fine-tunes
        self.check()

    def check(self) -> None:
        """What can be checked before any model loads or episode runs: the splits exist."""
        loop = self.cfg.loop
        splits = self.source.splits()
        wanted = {"loop.expert_split": loop.expert_split, "loop.eval_split": loop.eval_split}
        if loop.iterations:
            wanted["loop.search_split"] = loop.search_split
        for key, split in wanted.items():
            if split not in splits:
                raise ConfigError(f"{key}={split}: the {self.cfg.env.name} data has no such "
                                  f"split (it has {', '.join(splits) or 'none'})")
        if loop.iterations and loop.search_unimitated_tasks:
            self.search_tasks(loop.iterations)  # enough unimitated tasks for the last one

    @property
    def env(self) -> Env:
        if self._env is None:
            env = self.cfg.env
            self._env = make_env(env.name, max_steps=env.max_steps, mode=env.mode)
        return self._env

    # -- the whole algorithm -----------------------------------------------------------------

    def run(self, only: Sequence[str] | None = None) -> None:
        """Every stage of the plan in order, each skipping itself when done; ``only``: just
        these stages (``stage_names``), the rest left for a later resume."""
        from mctsep.adopt import adopt_phase1, recorded_source

        planned = self.plan()
        if only is not None:
            self.check_only(only)
        save_config(self.cfg, self.layout)
        source = self.imitation_from or recorded_source(self.layout.root)
        if source is not None:
            adopt_phase1(source, self.layout.root, self.cfg, say=self.say)
        for step in planned:
            if only is not None:
                if step.name not in only:
                    continue
                if missing := [p for p in step.needs if not p.exists()]:
                    writer = next((s.name for s in planned if missing[0] in s.writes), None)
                    add = f"add --only {writer!r}" if writer else "run the stage that writes it"
                    raise ConfigError(
                        f"--only {step.name!r}: it reads {missing[0]}, which "
                        f"{repr(writer) if writer else 'an earlier stage'} writes and is not "
                        f"there yet; {add} (stages run in the run's order), or resume without "
                        "--only to run every stage in order")
            self.stage(step.name, step.work, *step.args)

    def plan(self) -> list[PlannedStage]:
        """The run's stages in order, with the files of earlier stages each one reads."""
        loop, layout = self.cfg.loop, self.layout
        expert_rows = layout.iteration(0) / "expert_sft.jsonl"
        base = PlannedStage("eval: base model", self.evaluate,
                            (None, layout.eval_base, "base model"))
        # D_expert first, before the base evaluation: replaying walkthroughs takes seconds, and a
        # cap shorter than them is an error better met before anything expensive runs.
        steps = [PlannedStage("D_expert", self.expert_rows_file, writes=(expert_rows,))]
        if loop.eval_base and not loop.eval_base_last:
            steps.append(base)
        steps += [
            PlannedStage("expert SFT", self.expert_sft, needs=(expert_rows,),
                         writes=(layout.adapter(0),)),
            PlannedStage("eval: after expert SFT", self.evaluate,
                         (layout.adapter(0), layout.eval(0), "after expert SFT"),
                         (layout.adapter(0),)),
        ]
        for i in range(1, loop.iterations + 1):
            found = layout.search(i) / "summary.json"  # written last, after B and P
            steps.append(PlannedStage(f"iteration {i}: search", self.search, (i,),
                                      (self.handed(i - 1),), (found,)))
            steps.append(PlannedStage(f"iteration {i}: SFT on B", self.sft_on_b, (i,),
                                      (*self.b_sources(i), self.handed(i - 1)),
                                      (layout.adapter_sft(i),)))
            if loop.eval_sft_on_b:  # the paper's "w/o DPO" row, from the same data
                steps.append(PlannedStage(
                    f"iteration {i}: eval after SFT on B", self.evaluate,
                    (layout.adapter_sft(i), layout.eval_sft(i), f"after SFT on B {i}"),
                    (layout.adapter_sft(i),)))
            steps.append(PlannedStage(
                f"iteration {i}: DPO on P", self.dpo_on_p, (i,), (found, layout.adapter_sft(i)),
                (layout.adapter(i), layout.iteration(i) / "dpo_train.jsonl")))
            steps.append(PlannedStage(
                f"iteration {i}: eval after DPO", self.evaluate,
                (layout.adapter(i), layout.eval(i), f"after iteration {i}"),
                (layout.adapter(i),)))
            if i == 1 and loop.eval_without_b:  # the paper's "w/o B" row, from the same P
                steps.append(PlannedStage(
                    "ablation w/o B: DPO on P", self.dpo_without_b,
                    needs=(layout.iteration(1) / "dpo_train.jsonl", layout.adapter(0)),
                    writes=(layout.adapter_without_b,)))
                steps.append(PlannedStage(
                    "ablation w/o B: eval", self.evaluate,
                    (layout.adapter_without_b, layout.eval_without_b, "ablation w/o B"),
                    (layout.adapter_without_b,)))
        if loop.eval_base and loop.eval_base_last:
            steps.append(base)
        return steps

    def handed(self, i: int) -> Path:
        """The adapter iteration ``i`` hands to iteration ``i + 1`` (``loop.carry``): expert
        SFT's for i = 0, else the iteration's final one (after DPO) or its SFT on B's."""
        if i == 0 or self.cfg.loop.carry == "after_dpo":
            return self.layout.adapter(i)
        return self.layout.adapter_sft(i)

    def b_sources(self, i: int) -> list[Path]:
        """The searches whose B iteration ``i``'s SFT on B trains on (``loop.b_scope``): its
        own, or every one so far. Each search's summary.json, written after its B."""
        first = 1 if self.cfg.loop.b_scope == "all" else i
        return [self.layout.search(j) / "summary.json" for j in range(first, i + 1)]

    def train_config(self, i: int) -> TrainConfig:
        """The training settings of iteration ``i``'s SFT on B and DPO: ``train``'s, learning
        rates scaled by ``loop.lr_decay ** (i - 1)`` (iteration 1 and the w/o B ablation train
        at ``train``'s own)."""
        return self.cfg.train.scaled(self.cfg.loop.lr_decay ** max(i - 1, 0))

    def stage_names(self) -> list[str]:
        return [step.name for step in self.plan()]

    def check_only(self, only: Sequence[str]) -> None:
        """Refuse, before anything runs, an ``only`` naming no stage of this run."""
        names = self.stage_names()
        if unknown := [n for n in only if n not in names]:
            raise ConfigError(f"--only {unknown[0]!r}: this run has no such stage; its stages, "
                              f"in order: {'; '.join(names)}")

    def stage(self, name: str, work: Callable[..., Any], *args: Any) -> None:
        """Run one stage (it skips itself when done), add its wall time to ``timings.json``
        (killed or not: a resumed stage's time is the sum of its attempts), then pack."""
        with StageClock(self.layout, name):
            work(*args)
        self.pack()

    def pack(self) -> None:
        """Bring the archive up to date (nothing without one; unchanged files are skipped)."""
        if self.archive is not None:
            pack(self.layout.root, self.archive, say=self.say)
        self._packed_at = time.monotonic()

    def task_done(self, job: Any) -> None:
        """A search's tree, an evaluation's episode or a walkthrough is done: advance its bar,
        and pack when ``pack_every`` seconds have passed since the last pack."""
        if self.bars is not None and job is not None:
            self.bars.advance(job)
        if self.pack_every is not None and time.monotonic() - self._packed_at >= self.pack_every:
            self.pack()

    # -- stages ------------------------------------------------------------------------------

    def expert_sft(self) -> None:
        from mctsep.train.sft import train_sft

        out = self.layout.adapter(0)
        if out.exists():
            return
        rows = read_jsonl(self.expert_rows_file())

        def train(pending: Path) -> None:
            self.say(f"phase 1: SFT on {len(rows)} expert rows")
            train_sft(self.base_model, rows, pending, self.cfg.train, adapter=None,
                      callbacks=self._bar("phase 1: SFT"))

        def logs(pending: Path) -> None:
            write_json(self.layout.iteration(0) / "sft_log.json", _log_history(pending), indent=1)

        _adapter_stage(out, train, logs, "expert_sft", self.cfg.train.adapter_dtype)

    def expert_rows_file(self) -> Path:
        """iter_0/expert_sft.jsonl, written once (D_expert does not change on resume)."""
        path = self.layout.iteration(0) / "expert_sft.jsonl"
        if not path.exists():
            write_jsonl(path, self.expert_rows())
            failpoints.reached("stage.expert_rows.done")
        return path

    def expert_rows(self) -> list[dict[str, Any]]:
        """D_expert as SFT rows; an error, not an empty file, when no walkthrough wins."""
        loop = self.cfg.loop
        tasks = self.expert_tasks()
        self.say(f"phase 1: replaying {len(tasks)} expert walkthroughs ({loop.expert_split})")
        job = self.bars.add_task("D_expert", total=len(tasks)) if self.bars else None
        data = expert_data(self.env, tasks, self.cfg.search.exclude_actions,
                           on_task=lambda _t: self.task_done(job))
        cap = self.cfg.env.max_steps
        if not data.trajectories:
            raise TrainError(
                f"none of the {len(tasks)} expert walkthroughs wins within env.max_steps={cap} "
                f"(the longest has {data.longest_plan} steps): raise env.max_steps")
        if data.not_won:
            self.say(f"phase 1: warning: {data.not_won} of {len(tasks)} walkthroughs do not win "
                     f"within env.max_steps={cap} (longest: {data.longest_plan} steps); "
                     "they are left out of D_expert")
        # a visual environment's frames go beside the rows (iter_0/frames/<sha>.png)
        frames = FrameStore(self.layout.iteration(0) / "frames")
        return sft_rows(data.trajectories, self.cfg.policy, frames)

    def search(self, i: int) -> None:
        from mctsep.collect import collect, make_searcher, read_failures

        out = self.layout.search(i)
        if (out / "summary.json").exists():
            return
        tasks = self.search_tasks(i)
        self.say(f"iteration {i}: MCTS on {len(tasks)} {self.cfg.loop.search_split} tasks")
        adapter = self.handed(i - 1)
        cfg = self.cfg
        searcher = make_searcher(
            cfg.env, cfg.policy.model_copy(update={"adapter": str(adapter)}), cfg.search,
            cfg.parallel, build_policy=lambda _cfg: self._policy(adapter), engine=self.env,
        )
        job = self.bars.add_task(f"iter {i}: search", total=len(tasks)) if self.bars else None
        yields = collect(
            searcher, tasks, self.cfg.search, self.cfg.policy, out,
            on_task=lambda _y: self.task_done(job),
        )
        del searcher
        gc.collect()
        failpoints.reached(f"stage.search_{i}.done")
        b = sum(y.trajectories for y in yields)
        p = sum(y.pairs for y in yields)
        self.say(f"iteration {i}: |B| = {b}, |P| = {p}")
        for f in read_failures(out):
            self.say(f"iteration {i}: gave up {f.task} after {f.attempts} attempts: {f.reason}")

    def sft_on_b(self, i: int) -> None:
        from mctsep.train.sft import train_sft

        out = self.layout.adapter_sft(i)
        if out.exists():
            return
        sources = self.b_sources(i)
        rows = [row for found in sources for row in read_jsonl(found.parent / "sft.jsonl")]
        log = self.layout.iteration(i) / "sft_log.json"
        start = self.handed(i - 1)

        def train(pending: Path) -> None:
            if not rows:
                self.say(f"iteration {i}: B is empty; the policy passes to DPO unchanged")
                _copy_adapter(start, pending)
                return
            scope = f" (iterations 1-{i})" if len(sources) > 1 else ""
            config = self.train_config(i).for_b()
            rate = "" if config.learning_rate == self.cfg.train.learning_rate else \
                f" at learning rate {config.learning_rate:.3g}"
            self.say(f"iteration {i}: SFT on {len(rows)} rows of B{scope}{rate}")
            train_sft(self.base_model, rows, pending, config,
                      adapter=start, callbacks=self._bar(f"iter {i}: SFT"))

        def logs(pending: Path) -> None:
            if rows:
                write_json(log, _log_history(pending), indent=1)

        _adapter_stage(out, train, logs, f"sft_{i}", self.cfg.train.adapter_dtype)

    def dpo_on_p(self, i: int) -> None:
        out = self.layout.adapter(i)
        if out.exists():
            return
        it = self.layout.iteration(i)
        rows = read_jsonl(self.layout.search(i) / "dpo.jsonl")
        train, heldout = split_by_task(rows, self.cfg.loop.heldout_fraction, self.cfg.loop.seed)
        write_jsonl(it / "dpo_train.jsonl", train)
        write_jsonl(it / "dpo_heldout.jsonl", heldout)
        self._dpo(f"iteration {i}", self.layout.adapter_sft(i), train, heldout, out=out,
                  folder=it, name=f"dpo_{i}", bar=f"iter {i}: DPO", config=self.train_config(i))

    def dpo_without_b(self) -> None:
        """The paper's "w/o B": iteration 1's DPO rows (train and held out, as its DPO split
        them) trained from the expert-SFT adapter, so the one difference from iteration 1's
        policy is the SFT on B it skipped."""
        out = self.layout.adapter_without_b
        if out.exists():
            return
        it = self.layout.iteration(1)
        files = [it / "dpo_train.jsonl", it / "dpo_heldout.jsonl"]
        if missing := [f for f in files if not f.is_file()]:
            raise TrainError(f"{missing[0]} not found: the w/o B ablation trains on iteration "
                             "1's DPO rows, written by its DPO stage")
        train, heldout = (read_jsonl(f) for f in files)
        self.layout.without_b.mkdir(parents=True, exist_ok=True)  # its pending adapter's parent
        self._dpo("ablation w/o B", self.layout.adapter(0), train, heldout, out=out,
                  folder=self.layout.without_b, name="dpo_without_b", bar="w/o B: DPO",
                  config=self.cfg.train)

    def _dpo(self, who: str, start: Path, train: list[dict[str, Any]],
             heldout: list[dict[str, Any]], *, out: Path, folder: Path, name: str,
             bar: str, config: TrainConfig) -> None:
        """DPO from ``start`` into adapter ``out`` (``start`` copied when P is empty), its log
        and held-out preference metrics before/after into ``folder``; ``who`` leads each line."""
        from mctsep.train.dpo import train_dpo
        from mctsep.train.preference import (
            preference_metrics,
            preference_record,
            reference_gaps,
        )

        def train_on_p(pending: Path) -> None:
            if not train:
                copied = start.relative_to(self.layout.root).as_posix()
                self.say(f"{who}: P is empty; no DPO ({copied} copied unchanged)")
                _copy_adapter(start, pending)
                return
            rate = "" if config.learning_rate == self.cfg.train.learning_rate else \
                f" at learning rate {config.dpo_learning_rate or config.learning_rate:.3g}"
            self.say(f"{who}: DPO on {len(train)} pairs ({len(heldout)} held out){rate}")
            train_dpo(self.base_model, train, pending, config, adapter=start,
                      callbacks=self._bar(bar))

        def logs_and_metrics(pending: Path) -> None:
            if not train:
                return
            write_json(folder / "dpo_log.json", _log_history(pending), indent=1)
            # the margins are against DPO's own pi_ref, scored once for both rows
            if self.cfg.train.reference == "base":  # the base model
                reference = reference_gaps(self.base_model, None, heldout) if heldout else None
                before = _metrics(preference_metrics, self.base_model, start, heldout, reference)
            else:  # the adapter DPO started from: the "before" row's own gaps
                before = _metrics(preference_metrics, self.base_model, start, heldout,
                                  reference_adapter=start)
                reference = list(before["row_gaps"]) if before else None
            after = _metrics(preference_metrics, self.base_model, pending, heldout, reference)
            record = preference_record(before, after, len(heldout), len(train),
                                       self.cfg.train.reference)
            write_json(folder / "preference.json", record, indent=1)
            if changed := record["flips"]:
                self.say(f"{who}: held-out preference accuracy "
                         f"{before['accuracy']:.2f} -> {after['accuracy']:.2f} "
                         f"({changed['to_right']} rows became right, {changed['to_wrong']} "
                         "wrong)")

        _adapter_stage(out, train_on_p, logs_and_metrics, name, self.cfg.train.adapter_dtype)

    def evaluate(self, adapter: Path | None, out: Path, label: str) -> dict[str, Any]:
        from mctsep.evaluate import evaluate
        from mctsep.evaluate.workers import play_workers

        if (out / "eval.json").exists() and _all_played(out, self.eval_tasks()):
            import json

            return json.loads((out / "eval.json").read_text())
        tasks = self.eval_tasks()
        wanted = self.cfg.loop.eval_text_proposals
        proposals = self.cfg.policy.text_proposals if wanted is None else wanted
        # on the search's workers; a policy_factory's policy (tests) stays in this process
        workers = None if self.policy_factory is not None else play_workers(
            tasks, out, self.cfg.env, self._policy_config(adapter, proposals),
            self.cfg.env.max_steps, self.cfg.parallel)
        policy = None if workers else self._policy(adapter, proposals=proposals)
        job = self.bars.add_task(f"eval {label}", total=len(tasks)) if self.bars else None
        spec = registry.get(self.cfg.env.name)
        meta = {"model": self.cfg.policy.model or DEFAULT_MODEL,
                "adapter": str(adapter) if adapter else None, "stage": label,
                "env": self.cfg.env.name, "mode": spec.mode(self.cfg.env.mode),
                "split": self.cfg.loop.eval_split, "metric": spec.metric,
                "text_proposals": proposals}
        report = evaluate(
            tasks, None if workers else self.env, policy, out, self.cfg.env.max_steps, meta=meta,
            columns=spec.task_types,
            on_episode=lambda _e, _r: self.task_done(job), workers=workers,
        )
        del policy, workers
        gc.collect()
        stage = "_".join(out.relative_to(self.layout.root).parts)  # eval_base, iter_1_eval
        failpoints.reached(f"stage.{stage}.done")
        o = report["overall"]
        reward = (f"reward x 100 {100 * o['mean_progress']:.1f}, "
                  if meta["metric"] == "reward" else "")
        self.say(f"eval {label}: {reward}success {o['success_rate']:.2f} "
                 f"({o['successes']}/{o['tasks']}), steps {o['steps_all']:.1f}")
        return report

    # -- helpers -----------------------------------------------------------------------------

    def eval_tasks(self) -> list[Task]:
        loop = self.cfg.loop
        tasks = self.source.tasks(loop.eval_split)
        if loop.eval_sample == "stratified":
            chosen = set(stratified(tasks, loop.eval_limit, f"{loop.seed}:eval"))
            return [t for t in tasks if t in chosen]  # in the split's order
        return tasks[: loop.eval_limit]

    def expert_tasks(self) -> list[Task]:
        """Phase 1's walkthrough tasks: a seeded sample of the expert split."""
        loop = self.cfg.loop
        return self.sample(self.source.tasks(loop.expert_split), loop.expert_tasks, "expert")

    def search_tasks(self, i: int) -> list[Task]:
        """Iteration ``i``'s tasks: a seeded sample of the search split, without the tasks of
        iterations 1 .. i-1 where ``loop.unseen_search_tasks`` (recomputed, not read from disk:
        the samples are a function of the config alone)."""
        loop = self.cfg.loop
        pool = self.source.tasks(loop.search_split)
        if loop.search_unimitated_tasks and loop.search_split == loop.expert_split:
            imitated = set(self.expert_tasks())
            pool = [t for t in pool if t not in imitated]
            if len(pool) < loop.search_tasks * (i if loop.unseen_search_tasks else 1):
                raise ConfigError(
                    f"loop.search_unimitated_tasks: {loop.search_split!r} holds {len(pool)} "
                    f"tasks phase 1 did not imitate, fewer than iteration {i} needs "
                    f"({loop.search_tasks} a search); lower loop.expert_tasks or "
                    "loop.search_tasks, or search another split (loop.search_split)")
        if not loop.unseen_search_tasks:
            return self.sample(pool, loop.search_tasks, f"s{i}")
        for j in range(1, i + 1):
            tasks = self.sample(pool, loop.search_tasks, f"s{j}")
            searched = set(tasks)
            pool = [t for t in pool if t not in searched]
        return tasks

    def sample(self, tasks: list[Task], n: int | None, salt: str) -> list[Task]:
        """A seeded sample of the expert or search split, drawn as ``loop.task_sample`` says."""
        return draw(tasks, n, f"{self.cfg.loop.seed}:{salt}", self.cfg.loop.task_sample)

    def _bar(self, label: str) -> list[Any] | None:
        from mctsep.train.progress import ProgressCallback

        return [ProgressCallback(self.bars, label)] if self.bars else None

    def _policy(self, adapter: Path | None, proposals: int | None = None):
        """The acting policy on ``adapter``; ``proposals`` overrides policy.text_proposals."""
        from mctsep.policy.factory import make_policy

        if self.policy_factory is not None:
            return self.policy_factory(adapter)
        return make_policy(self._policy_config(adapter, proposals))

    def _policy_config(self, adapter: Path | None, proposals: int | None = None) -> PolicyConfig:
        update: dict[str, Any] = {"adapter": str(adapter) if adapter else None}
        if proposals is not None:
            update["text_proposals"] = proposals
        return self.cfg.policy.model_copy(update=update)


def split_by_task(
    rows: list[dict[str, Any]], heldout_fraction: float, seed: int
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Hold out whole tasks (not single rows), so held-out accuracy measures generalisation."""
    def held(task: str) -> bool:
        digest = hashlib.sha256(f"{seed}:{task}".encode()).digest()
        return digest[0] / 256 < heldout_fraction

    tasks = sorted({r["task"] for r in rows})
    if len(tasks) >= 2 and heldout_fraction > 0 and not any(held(t) for t in tasks):
        forced = tasks[-1]  # keep at least one task out, or there is nothing to measure
        return [r for r in rows if r["task"] != forced], [r for r in rows if r["task"] == forced]
    return [r for r in rows if not held(r["task"])], [r for r in rows if held(r["task"])]


def add_time(layout: RunLayout, stage: str, seconds: float) -> None:
    """Add ``seconds`` to ``stage``'s wall time in the run's ``timings.json`` (stages in the
    order they first ran; a stage found done adds a fraction of a second)."""
    path = layout.timings
    try:
        timings = json.loads(path.read_text()) if path.is_file() else {}
    except ValueError:  # a damaged file loses the record, never the run
        timings = {}
    timings[stage] = round(float(timings.get(stage, 0.0)) + seconds, 1)
    write_json(path, timings, indent=1)


# How often a running stage's wall time is written to timings.json (StageClock).
CLOCK_SECONDS = 60.0


class StageClock:
    """Adds a stage's wall time to ``timings.json`` every ``CLOCK_SECONDS`` while it runs and
    the rest when it ends. Why not once at the end: a session's end kills the process outright
    (SIGKILL runs no ``finally``), and the uniform WebShop run lost 89 of its search's 124
    minutes and 43 of an evaluation's 133 that way; now a kill loses at most a minute."""

    def __init__(self, layout: RunLayout, stage: str) -> None:
        self.layout, self.stage = layout, stage
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._tick, name=f"clock: {stage}", daemon=True)

    def __enter__(self) -> StageClock:
        self._last = time.perf_counter()
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self._flush()

    def _tick(self) -> None:
        while not self._stop.wait(CLOCK_SECONDS):
            self._flush()

    def _flush(self) -> None:
        with self._lock:
            now = time.perf_counter()
            add_time(self.layout, self.stage, now - self._last)
            self._last = now


def _adapter_stage(
    final: Path, train: Callable[[Path], None], finish: Callable[[Path], None], name: str,
    dtype: str | None = None,
) -> None:
    """Train into ``.<final>.pending`` (unless a finished one is there), round its weights to
    ``dtype`` (``train.adapter_dtype``), write the files that depend on it with ``finish``, then
    rename it to ``final``: the stage's marker, written last. The heap pages training used go
    back to the system afterwards (core/memory.py), so evaluation workers beside this process
    find them free."""
    pending = final.with_name(f".{final.name}.pending")
    if not pending.exists():
        train(pending)  # the trainers rename a complete adapter folder into place
        failpoints.reached("adapter.saved")
    round_adapter(pending, dtype)  # idempotent: a resumed stage rounds at most once
    finish(pending)
    release_memory()
    failpoints.reached("adapter.logs")
    pending.rename(final)
    failpoints.reached(f"stage.{name}.done")


def _log_history(adapter: Path) -> list[dict[str, Any]]:
    from mctsep.train.output import read_log

    return read_log(adapter)["log_history"]


def _metrics(fn: Any, base: str, adapter: Path, rows: list[dict[str, Any]],
             reference: list[float] | None = None,
             reference_adapter: Path | None = None) -> dict | None:
    return asdict(fn(base, adapter, rows, reference_adapter, reference=reference)) if rows \
        else None


def _all_played(out: Path, tasks: list[Task]) -> bool:
    from mctsep.evaluate.play import episode_path

    return all(episode_path(out, t).exists() for t in tasks)


def _copy_adapter(src: Path, dst: Path) -> None:
    tmp = dst.with_name(f".{dst.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp)
    tmp.rename(dst)
