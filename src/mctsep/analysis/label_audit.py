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

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from mctsep.envs.base import Env, EnvError, Oracle, Snapshot, Task

VERDICTS = ("agree", "disagree", "tie")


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

    @property
    def verdict(self) -> str:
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
) -> list[PairAudit]:
    """One PairAudit per row. A decision point is replayed once and restored for each of its
    children (the pairs of one node share it; the planner takes ~10 ms on most states and
    minutes on a few deep ones, so a long audit is resumed: ``done`` holds the verdicts of the
    first rows from an earlier attempt, checked against them and not asked again)."""
    replayer = _Replayer(env)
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
        audit = PairAudit(
            task=task.id, depth=len(prefix), chosen=chosen, rejected=rejected,
            q_chosen=float(row.get("q_chosen", 0.0)), q_rejected=float(row.get("q_rejected", 0.0)),
            n_rejected=int(row.get("n_rejected", 0)),
            plan_chosen=replayer.plan_after(task, prefix, chosen),
            plan_rejected=replayer.plan_after(task, prefix, rejected),
        )
        out.append(audit)
        if on_row is not None:
            on_row(audit)
    return out


class _Replayer:
    """Snapshots of the decision points of the current task, so each is replayed only once."""

    def __init__(self, env: Env) -> None:
        if not isinstance(env, Oracle):
            raise EnvError(f"{type(env).__name__} has no oracle (steps_to_goal): the label audit "
                           "needs an environment with a planner, such as --env alfworld")
        self.env = env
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
        return env.steps_to_goal()  # type: ignore[union-attr]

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
    """Verdict counts and the agreement rate among pairs the oracle is not indifferent to."""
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
