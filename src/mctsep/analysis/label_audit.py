"""Checking MCTS's preference labels against ALFWorld's planner.

Why: a pair (chosen, rejected) in P says Q(chosen) > Q(rejected), where a Q of a child visited
once is one greedy rollout of the policy. Whether DPO can learn anything transferable from P
depends on how often that label is right, which the paper never measures. The planner knows the
whole state, so the length of its plan after each action is an oracle's verdict: the label
agrees when the chosen action leaves the shorter plan, disagrees when it leaves the longer one,
and ties when both leave plans of one length (the oracle is indifferent, e.g. two rooms that
are equally far from the goal).

Rows are the DPO rows ``mctsep search`` writes (``dpo.jsonl``): each names its task and the
actions from the task's start to the decision point, so a pair is audited by replaying them.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import asdict, dataclass
from typing import Any

from mctsep.envs.base import Env, EnvError, Oracle, Snapshot, Task

# undecided: the planner found no answer within the time limit for one of the two actions; such
# pairs are counted apart, never as agreement or ties
VERDICTS = ("agree", "disagree", "tie", "undecided")


@dataclass(frozen=True, slots=True)
class PairAudit:
    task: str
    depth: int  # actions from the task's start to the decision point
    chosen: str
    rejected: str
    q_chosen: float
    q_rejected: float
    n_rejected: int
    # the planner's plan length after each action (None: no plan, the goal became unreachable)
    plan_chosen: int | None
    plan_rejected: int | None
    # the planner ran past the time limit on one of the two states (its plan_* is then None)
    undecided: bool = False

    @property
    def verdict(self) -> str:
        if self.undecided:
            return "undecided"
        c, r = self.plan_chosen, self.plan_rejected
        if c is None and r is None:
            return "tie"
        if c is None or r is None:
            return "agree" if r is None else "disagree"
        return "agree" if c < r else "disagree" if c > r else "tie"

    @property
    def q_gap(self) -> float:
        return self.q_chosen - self.q_rejected


def _reply(row: Mapping[str, Any], side: str) -> str:
    return row[side][-1]["content"]  # DPO rows hold replies as message lists (train/datasets.py)


def audit_pairs(
    env: Env,
    tasks: Mapping[str, Task],
    rows: Iterable[Mapping[str, Any]],
    on_row: Callable[[PairAudit], None] | None = None,
    done: Sequence[PairAudit] = (),
    plan_seconds: float | None = None,
) -> list[PairAudit]:
    """One PairAudit per row. A decision point is replayed once and restored for each of its
    children (the pairs of one node share it; the planner takes ~10 ms on most states and
    minutes on a few deep ones, so a long audit is resumed: ``done`` holds the verdicts of the
    first rows from an earlier attempt, checked against them and not asked again).

    ``plan_seconds``: the planner's time limit per state (None: none). A pair whose planner
    runs past it on either action is ``undecided`` and counted apart (measured: one kitchen state
    of the reference run kept fast-downward busy for more than 30 minutes)."""
    replayer = _Replayer(env, plan_seconds)
    out: list[PairAudit] = []
    for number, row in enumerate(rows):
        if number < len(done):
            _check_done(done[number], row, number + 1)
            out.append(done[number])
            continue
        task = tasks.get(row["task"])
        if task is None:
            raise EnvError(f"pair row names task {row['task']!r}, which no split of the "
                           "environment lists: audit rows with the data they were searched on")
        prefix = tuple(row["actions"])
        chosen, rejected = _reply(row, "chosen"), _reply(row, "rejected")
        plans, late = [], False
        for action in (chosen, rejected):
            try:
                plans.append(replayer.plan_after(task, prefix, action))
            except PlannerTimeout:
                plans.append(None)
                late = True
        audit = PairAudit(
            task=task.id, depth=len(prefix), chosen=chosen, rejected=rejected,
            q_chosen=float(row.get("q_chosen", 0.0)), q_rejected=float(row.get("q_rejected", 0.0)),
            n_rejected=int(row.get("n_rejected", 0)),
            plan_chosen=plans[0], plan_rejected=plans[1], undecided=late,
        )
        out.append(audit)
        if on_row is not None:
            on_row(audit)
    return out


class PlannerTimeout(Exception):
    """The planner ran past the audit's time limit on one state."""


def _plan_length(env: Oracle) -> int | None:
    return env.steps_to_goal()


def timed_plan_length(env: Oracle, seconds: float) -> int | None:
    """``env.steps_to_goal()`` in a forked child, killed after ``seconds`` (PlannerTimeout).

    Why a process: ALFWorld's planner is fast-downward called in-process from C, which no
    signal or thread can interrupt; a forked child inherits the current state without pickling
    it, and killing it leaves this process's game untouched."""
    from pebble import concurrent
    from pebble.common import ProcessExpired

    run = concurrent.process(timeout=seconds, context=multiprocessing.get_context("fork"))
    try:
        return run(_plan_length)(env).result()
    except FutureTimeout as exc:
        raise PlannerTimeout(f"no plan within {seconds:g} s") from exc
    except ProcessExpired as exc:
        raise EnvError(f"the planner's process died ({exc}): the state crashes fast-downward; "
                       "audit without this pair's rows") from exc


class _Replayer:
    """Snapshots of the decision points of the current task, so each is replayed only once."""

    def __init__(self, env: Env, plan_seconds: float | None = None) -> None:
        if not isinstance(env, Oracle):
            raise EnvError(f"{type(env).__name__} has no oracle (steps_to_goal): the label audit "
                           "needs an environment with a planner, such as --env alfworld")
        self.env = env
        self.plan_seconds = plan_seconds
        self.won = False
        self.task: Task | None = None
        self.points: dict[tuple[str, ...], Snapshot] = {}

    def plan_after(self, task: Task, prefix: tuple[str, ...], action: str) -> int | None:
        env = self.env
        if task != self.task:
            self.task, self.points = task, {}
        if prefix in self.points:
            env.restore(self.points[prefix])
            self.won = False  # decision points are never won states (checked when saved)
        else:
            env.reset(task)
            self.won = False
            for i, a in enumerate(prefix, 1):
                self._step(task, a, i)
            self.points[prefix] = env.snapshot()
        self._step(task, action, len(prefix) + 1)
        if self.plan_seconds is None:
            return env.steps_to_goal()  # type: ignore[union-attr]
        return timed_plan_length(env, self.plan_seconds)  # type: ignore[arg-type]

    def _step(self, task: Task, action: str, i: int) -> None:
        if self.won:
            raise EnvError(f"{task.id}: the game is won before action {i} '{action}'; the rows "
                           "do not come from this game")
        if action not in self.env.actions():
            raise EnvError(f"{task.id}: action {i} '{action}' is not admissible on replay; the "
                           "rows come from another version of the game files")
        self.won = self.env.step(action).won


def _check_done(audit: PairAudit, row: Mapping[str, Any], number: int) -> None:
    same = (audit.task, audit.depth, audit.chosen, audit.rejected) == (
        row["task"], len(row["actions"]), _reply(row, "chosen"), _reply(row, "rejected"))
    if not same:
        raise EnvError(f"row {number} is not the pair the earlier audit's verdict {number} is "
                       "about: the partial verdicts come from other rows; delete them to audit "
                       "these rows from the start")


def from_json(row: Mapping[str, Any]) -> PairAudit:
    """A PairAudit from a ``to_json`` row (its ``verdict`` is derived, so it is dropped)."""
    return PairAudit(**{k: v for k, v in row.items() if k != "verdict"})


def counts(audits: Sequence[PairAudit]) -> dict[str, Any]:
    """Verdict counts and the agreement rate among pairs the oracle is not indifferent to
    (undecided pairs, where the planner ran out of time, count in neither)."""
    n = {v: sum(a.verdict == v for a in audits) for v in VERDICTS}
    decided = n["agree"] + n["disagree"]
    return {"pairs": len(audits), **n, "agreement": n["agree"] / decided if decided else None}


def by_q_gap(
    audits: Sequence[PairAudit], margins: Sequence[float] = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3)
) -> list[dict[str, Any]]:
    """What ``search.pair_margin`` would keep at each margin, and how often it is right."""
    return [{"margin": m, **counts([a for a in audits if a.q_gap > m])} for m in margins]


def to_json(audits: Sequence[PairAudit]) -> list[dict[str, Any]]:
    return [{**asdict(a), "verdict": a.verdict} for a in audits]


def oracle_accuracy(audits: Sequence[PairAudit], gaps: Sequence[float]) -> dict[str, Any]:
    """How often a policy ranks the planner's better action first, from its per-row log-prob
    gaps (chosen - rejected, ``PreferenceMetrics.row_gaps`` of the same rows, in order).

    Why: P's own labels are partly wrong, so accuracy on them caps below 1 and can fall while
    the policy improves; this is the accuracy against the oracle, on the pairs it decides."""
    if len(audits) != len(gaps):
        raise ValueError(f"{len(audits)} audited rows but {len(gaps)} gaps: pass the row_gaps "
                         "measured on the same rows")
    right = decided = 0
    for audit, gap in zip(audits, gaps, strict=True):
        if audit.verdict in ("agree", "disagree"):
            decided += 1
            right += (gap > 0) == (audit.verdict == "agree")
    return {"decided": decided, "right": right, "accuracy": right / decided if decided else None}
