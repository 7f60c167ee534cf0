"""``mctsep audit``: how often MCTS's preference pairs agree with ALFWorld's planner."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.table import Table

from mctsep.cli.progress import task_progress
from mctsep.cli.tables import print_table
from mctsep.config import ConfigError
from mctsep.core.atomic import write_json
from mctsep.core.folder import ensure_writable
from mctsep.envs.registry import make_env, task_source

if TYPE_CHECKING:
    from mctsep.analysis.label_audit import PairAudit

console = Console()


def audit(
    pairs: Path = typer.Argument(..., help="DPO rows: a search's dpo.jsonl (or .jsonl.gz)."),
    out: Path | None = typer.Option(None, "--out", help=(
        "Write every pair's verdict here; while it runs, each verdict is also appended to "
        "OUT.partial.jsonl, from which a killed audit resumes.")),
    env: str = typer.Option("alfworld", "--env", help="An environment with an oracle (alfworld)."),
    data: str | None = typer.Option(None, help="ALFWorld data folder (default: $ALFWORLD_DATA)."),
    preference: Path | None = typer.Option(
        None, help="An iteration's preference.json, when PAIRS is its dpo_heldout.jsonl: also "
        "report how often the policy before / after DPO ranks the planner's better action first."),
    plan_seconds: float = typer.Option(
        60.0, "--plan-seconds", min=0.1, help="The planner's time limit per state: a pair it "
        "cannot plan in time is counted undecided, apart from agreement and ties (most states "
        "take ~10 ms, a few deep kitchens hours)."),
) -> None:
    """Replay each pair and ask the planner which action leaves the shorter plan."""
    from mctsep.analysis import label_audit
    from mctsep.train.datasets import read_jsonl

    if not pairs.is_file():
        raise ConfigError(f"{pairs} not found: pass a dpo.jsonl written by `mctsep search`")
    if preference is not None:  # checked now, not after the whole audit has run
        _read_preference(preference)
    if out is not None:
        ensure_writable(out.parent, "--out's folder")
        if out.is_dir():
            raise ConfigError(f"--out {out} is a folder: pass a file path (verdicts.json)")
    rows = read_jsonl(pairs)
    if not rows:
        raise ConfigError(f"{pairs} holds no rows: nothing to audit")
    for number, row in enumerate(rows, start=1):
        missing = sorted({"task", "actions", "chosen", "rejected"} - row.keys())
        if missing:
            raise ConfigError(f"{pairs}: row {number} lacks {', '.join(missing)}: audit needs the "
                              "DPO rows of `mctsep search` (they name the task and the actions "
                              "before the pair)")
    source = task_source(env, data)
    # Listing a split reads every game file (train: 3,553); list only the ones the rows name.
    named = [s for s in source.splits() if any(f"/{s}/" in r["task"] for r in rows)]
    tasks = {t.id: t for split in named or source.splits() for t in source.tasks(split)}
    # A pair may sit deep in a tree; the audit's replays must never hit an episode cap.
    game = make_env(env, max_steps=10_000)
    partial = None if out is None else out.with_name(out.name + PARTIAL)
    done = _read_partial(partial, len(rows))
    if done:
        console.print(f"resuming: {len(done)} of {len(rows)} verdicts from {partial}",
                      highlight=False)
    with task_progress(console) as bar, _appender(partial) as keep:
        job = bar.add_task("asking the planner", total=len(rows))

        def on_row(audit: PairAudit) -> None:
            keep(audit)
            bar.advance(job)

        bar.advance(job, len(done))
        audits = label_audit.audit_pairs(game, tasks, rows, on_row, done, plan_seconds)
    table = Table(title=f"{pairs.name}: MCTS labels vs the planner")
    for col in ("Q margin >", "pairs", *label_audit.VERDICTS, "agreement"):
        table.add_column(col, justify="right")
    rows_by_margin = label_audit.by_q_gap(audits)
    for r in rows_by_margin:
        rate = "-" if r["agreement"] is None else f"{r['agreement']:.2f}"
        table.add_row(f"{r['margin']:.2f}", *(str(r[k]) for k in
                      ("pairs", *label_audit.VERDICTS)), rate)
    print_table(console, table)
    console.print("agreement = agree / (agree + disagree): ties are pairs whose two actions leave "
                  f"plans of one length; undecided ones the planner did not plan within "
                  f"{plan_seconds:g} s.", highlight=False)
    result = {"pairs": str(pairs), "plan_seconds": plan_seconds,
              "overall": label_audit.counts(audits),
              "by_margin": rows_by_margin}
    if preference is not None:
        result["oracle_accuracy"] = _oracle(audits, preference)
    if out is not None:
        write_json(out, {**result, "rows": label_audit.to_json(audits)}, indent=1)
        partial.unlink(missing_ok=True)  # type: ignore[union-attr]
        console.print(f"verdicts -> {out}", highlight=False)


PARTIAL = ".partial.jsonl"


def _read_partial(partial: Path | None, total: int) -> list[PairAudit]:
    """The verdicts a killed audit appended, in row order; a torn last line (the kill came
    mid-write) is dropped and asked again."""
    from mctsep.analysis.label_audit import from_json

    if partial is None or not partial.is_file():
        return []
    done = []
    for line in partial.read_text().splitlines():
        try:
            done.append(from_json(json.loads(line)))
        except (json.JSONDecodeError, TypeError):
            break
    if len(done) > total:
        raise ConfigError(f"{partial} holds {len(done)} verdicts for {total} rows: it is another "
                          "audit's; delete it to audit these rows from the start")
    return done


@contextmanager
def _appender(partial: Path | None) -> Iterator[Callable[[PairAudit], None]]:
    """Append each new verdict to ``partial`` as one flushed JSON line (None: keep nothing)."""
    from mctsep.analysis.label_audit import to_json

    if partial is None:
        yield lambda _a: None
        return
    _drop_torn_tail(partial)
    with partial.open("a") as fh:

        def keep(audit: PairAudit) -> None:
            fh.write(json.dumps(to_json([audit])[0]) + "\n")
            fh.flush()

        yield keep


def _drop_torn_tail(partial: Path) -> None:
    """Cut a last line without its newline (a kill mid-write), so appends start on a new line."""
    if partial.is_file():
        text = partial.read_text()
        if text and not text.endswith("\n"):
            partial.write_text(text[: text.rfind("\n") + 1])


def _read_preference(preference: Path) -> dict:
    from mctsep.core.files import read_json

    if not preference.is_file():
        raise ConfigError(f"{preference} not found: pass an iteration's preference.json")
    return read_json(preference, dict, "pass an iteration's preference.json")


def _oracle(audits: list[PairAudit], preference: Path) -> dict[str, dict]:
    from mctsep.analysis.label_audit import oracle_accuracy

    data = _read_preference(preference)
    found = {}
    for stage in ("before", "after"):
        gaps = (data.get(stage) or {}).get("row_gaps")
        if gaps is None:
            continue
        if len(gaps) != len(audits):
            raise ConfigError(f"{preference} measured {len(gaps)} rows, PAIRS holds {len(audits)}:"
                              " pass the same iteration's dpo_heldout.jsonl")
        found[stage] = oracle_accuracy(audits, gaps)
        r = found[stage]
        console.print(f"{stage} DPO: the policy ranks the planner's better action first in "
                      f"{r['right']} of {r['decided']} decided pairs", highlight=False)
    return found
