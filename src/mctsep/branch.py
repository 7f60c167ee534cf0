"""A new run that shares another run's finished stages up to the first one a changed setting reads
(``mctsep branch SOURCE --out NEW --set KEY=VALUE``, then ``mctsep run --resume NEW``).

Why: a lever on P or on DPO (``search.pair_margin``, ``train.rpo_alpha``, ...) is measured by
repeating DPO from the same SFT-on-B adapter on the same trees, so that the comparison differs in
that setting alone; on a 2-core CPU everything before DPO is hours. It was done by hand twice
(results/2026-12-17-pair-rule/mine_pairs.py, results/2026-12-24-webshop-pair-margin/prepare.py);
this is those scripts' work as one command that refuses what would make the branch inconsistent.

What may change, and what it redoes:

- P's mining (``MINING``): the search's trees do not depend on it, so iteration 1's B and P are
  derived again from the source's trees (its ``summary.json``, the search's marker, is removed;
  the search stage then finds every tree and only rewrites the rows), then DPO onwards.
- B's mining (``B_MINING``): the same re-derivation, and, since B changes, SFT on B and its
  evaluation as for SFT on B's own settings.
- DPO's own settings (``DPO_ONLY``): iteration 1's DPO on P and everything after it.
- SFT on B's own settings (``SFT_ON_B_ONLY``): iteration 1's SFT on B, its evaluation, and DPO
  onwards (DPO starts from the SFT-on-B adapter); the w/o B ablation, which never reads B, is kept.
- What iteration 1 hands to iteration 2 (``LATER``, ``loop.carry``): iteration 2 onwards;
  all of iteration 1 is kept. A change of which B the later SFT on B trains on
  or of how fast later iterations learn (``AFTER_SEARCH_2``: ``loop.b_scope``,
  ``loop.lr_decay``) also keeps iteration 2's search: from its SFT on B on.
- Where and how fast the run runs (``NOT_READ``): nothing.
- More iterations (``EXTENDS``, ``loop.iterations`` raised): nothing; the resumed branch runs
  the iterations after the source's (fewer are refused: they would drop finished stages).

Everything after iteration 1's DPO depends on it (the w/o B ablation trains on its rows, iteration
2 searches with its adapter), so those stages go too; phase 1, iteration 1's search, SFT on B and
its evaluation (unless SFT on B's settings change), and the base model's evaluation are kept byte
for byte, with their wall times. Any
other setting is read by phase 1 or the search: refused, naming ``mctsep run --imitation-from``,
which takes phase 1 when it does not read the setting. The branch is assembled in a hidden
staging folder and renamed into place last, so a refused or killed branch leaves nothing.
``branched.json`` records the source, each changed setting (from, to) and what was removed.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mctsep.adopt import DPO_ONLY
from mctsep.archive import is_archive, unpack
from mctsep.config import RunConfig, apply_overrides
from mctsep.core.atomic import write_json
from mctsep.core.errors import UserError
from mctsep.core.files import read_json
from mctsep.core.folder import SETTINGS_FILE, flatten, read_settings
from mctsep.core.layout import RunLayout

BRANCHED = "branched.json"
MINING = ("search.pair_rule", "search.pair_margin", "search.pair_min_visits")
B_MINING = ("search.b_rule",)
SFT_ON_B_ONLY = ("train.b_epochs", *B_MINING)
# read first by iteration 2 (which adapter it starts from, which B its SFT on B trains on)
LATER = ("loop.carry", "loop.b_scope", "loop.lr_decay")
# of those, read first by iteration 2's SFT on B: its search is kept
AFTER_SEARCH_2 = ("loop.b_scope", "loop.lr_decay")
# read by no stage's output (parallel.*: where the searches run; the rest: speed and logging)
NOT_READ = ("parallel.", "search.memoise", "train.threads", "train.logging_steps",
            "train.checkpoint_steps", "train.dpo_shared_prompt")
# raised, adds iterations after the source's and redoes nothing (no stage reads T: iteration
# i's search tasks are a function of i and the seed alone, Pipeline.search_tasks)
EXTENDS = "loop.iterations"
# the report is drawn again from the files (`mctsep report`)
REPORT = ("report.html", "plots", "trees")


class BranchError(UserError):
    """A branch that would not be a consistent run: a missing source, a taken --out, a setting
    an earlier stage reads."""


def _free(key: str) -> bool:
    return key == EXTENDS or any(key.startswith(p) if p.endswith(".") else key == p
                                 for p in NOT_READ)


def changed_settings(before: RunConfig, after: RunConfig) -> dict[str, tuple[Any, Any]]:
    """Each flattened config key whose value differs: key -> (before, after)."""
    old, new = flatten(before.model_dump(mode="json")), flatten(after.model_dump(mode="json"))
    return {k: (old.get(k), new.get(k)) for k in sorted(set(old) | set(new))
            if old.get(k) != new.get(k)}


def check_changes(changed: dict[str, tuple[Any, Any]]) -> None:
    """Refuse a change that a stage the branch keeps has read, and fewer iterations."""
    if EXTENDS in changed and changed[EXTENDS][1] < changed[EXTENDS][0]:
        before, after = changed[EXTENDS]
        raise BranchError(f"--set {EXTENDS}={after}: the source runs {before}; a branch adds "
                          "iterations after the source's, it never drops finished ones (its "
                          "stages are the earlier iterations' record)")
    for key in changed:
        if key not in (*MINING, *DPO_ONLY, *SFT_ON_B_ONLY, *LATER) and not _free(key):
            raise BranchError(
                f"--set {key}: phase 1 or the search reads it, and a branch keeps their files; "
                "start a new run (`mctsep run --imitation-from SOURCE` takes phase 1 when it "
                "does not read the setting). A branch changes P's mining "
                f"({', '.join(MINING)}), DPO's settings ({', '.join(DPO_ONLY)}), B's mining and "
                f"SFT on B's ({', '.join(SFT_ON_B_ONLY)}), and what iteration 1 hands on "
                f"({', '.join(LATER)})")


def _sft_on_b_only(changed: dict[str, tuple[Any, Any]]) -> bool:
    """Every change that is not free is SFT on B's or iteration 2's: the w/o B ablation (DPO
    on P from the expert-SFT adapter) does not read it."""
    return all(k in (*SFT_ON_B_ONLY, *LATER) or _free(k) for k in changed)


def _later_only(changed: dict[str, tuple[Any, Any]]) -> bool:
    """Every change that is not free is read first by iteration 2: iteration 1 is kept."""
    return all(k in LATER or _free(k) for k in changed)


def _after_search_2(changed: dict[str, tuple[Any, Any]]) -> bool:
    """Every change that is not free is read first by iteration 2's SFT on B: its search is
    kept (the trees and rows do not depend on it)."""
    return all(k in AFTER_SEARCH_2 or _free(k) for k in changed)


def _remines(changed: dict[str, tuple[Any, Any]]) -> bool:
    """Some change is B's or P's mining, so iteration 1's rows are derived again from its trees."""
    return any(k in (*MINING, *B_MINING) for k in changed)


def _touches_sft_on_b(changed: dict[str, tuple[Any, Any]]) -> bool:
    """Some change is SFT on B's own, so iteration 1's SFT on B and its evaluation are redone."""
    return any(k in SFT_ON_B_ONLY for k in changed)


def redone(layout: RunLayout, changed: dict[str, tuple[Any, Any]]) -> list[Path]:
    """The files and folders the changes make stale: iteration 1's DPO and all after it, with
    an SFT-on-B change iteration 1's SFT on B and its evaluation, and with a mining change
    iteration 1's search marker (its rows are derived again from the trees)."""
    if all(_free(k) for k in changed):
        return []
    it = layout.iteration(1)
    stale = []
    if _touches_sft_on_b(changed):
        stale += [layout.adapter_sft(1), it / "sft_log.json", layout.eval_sft(1)]
    if not _later_only(changed):  # a change of what iteration 1 hands on keeps iteration 1
        stale += [layout.adapter(1), it / "dpo_train.jsonl", it / "dpo_heldout.jsonl",
                  it / "dpo_log.json", it / "preference.json", layout.eval(1)]
    if not _sft_on_b_only(changed):
        stale.append(layout.without_b.parent)
    for i in (i for i in layout.iterations() if i >= 2):
        if i == 2 and _after_search_2(changed):
            stale += [p for p in layout.iteration(2).iterdir() if p != layout.search(2)]
        else:
            stale.append(layout.iteration(i))
    if _remines(changed):
        stale.append(layout.search(1) / "summary.json")
    stale += [layout.root / name for name in REPORT]
    return [p for p in stale if p.exists()]


def stale_timing(stage: str, changed: dict[str, tuple[Any, Any]]) -> bool:
    """A ``timings.json`` stage whose files ``redone`` removes."""
    if stage.startswith(("iteration 1: DPO", "iteration 1: eval after DPO")):
        return not _later_only(changed)
    if stage.startswith("ablation w/o B"):
        return not _sft_on_b_only(changed)
    if stage.startswith(("iteration 1: SFT on B", "iteration 1: eval after SFT on B")):
        return _touches_sft_on_b(changed)
    head = stage.split(":", 1)[0]
    if head.startswith("iteration ") and head.removeprefix("iteration ").isdigit():
        if stage == "iteration 2: search":
            return not _after_search_2(changed)
        return int(head.removeprefix("iteration ")) >= 2
    return False


def branch(source: Path, out: Path, sets: list[str],
           say: Callable[[str], None] = print) -> dict[str, tuple[Any, Any]]:
    """Make run folder ``out`` from run folder or archive ``source`` with ``sets`` applied
    (``KEY=VALUE`` as ``--set`` takes them); returns what changed."""
    from mctsep.pipeline import load_config, save_config
    from mctsep.provenance import run_settings

    source, out = Path(source), Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BranchError(f"--out {out} exists: a branch is a new run folder; pass another "
                          "--out (or remove it)")
    if not (source / "config.yaml").is_file() and not is_archive(source):
        raise BranchError(f"{source}: not a run folder or a run archive (no config.yaml or "
                          "ARCHIVE.json); pass what `mctsep run --out` or `--archive` wrote")
    if not sets:
        raise BranchError("give at least one --set KEY=VALUE: a branch without a change is a "
                          "copy (`mctsep archive unpack` makes one)")
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.parent / f".{out.name}.branch.tmp"  # core.folder.is_temporary's pattern
    shutil.rmtree(staging, ignore_errors=True)
    try:
        _fetch(source, staging)
        before = load_config(staging)
        after = apply_overrides(before, sets)
        changed = changed_settings(before, after)
        if not changed:
            raise BranchError(f"--set {' '.join(sets)}: the source already has these values; "
                              "nothing would differ")
        check_changes(changed)
        layout = RunLayout(staging)
        stale = redone(layout, changed)
        for path in stale:
            shutil.rmtree(path) if path.is_dir() else path.unlink()
        remined = _remines(changed)
        if layout.timings.is_file():
            kept = {k: v for k, v in read_json(layout.timings, dict).items()
                    if not stale_timing(k, changed)}
            write_json(layout.timings, kept, indent=1)
        save_config(after, layout)
        _record_settings(staging, flatten(run_settings(after)), changed)
        history = read_json(staging / BRANCHED, list) if (staging / BRANCHED).is_file() else []
        write_json(staging / BRANCHED, [*history, {
            "source": str(source),
            "changed": {k: list(v) for k, v in changed.items()},
            "removed": [str(p.relative_to(staging)) for p in stale],
        }], indent=1)
        if out.exists():
            out.rmdir()  # empty (checked above)
        staging.rename(out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    what = ", ".join(f"{k} {v[0]} -> {v[1]}" for k, v in changed.items())
    if remined:
        redo = "iteration 1's B and P from its trees, " + (
            "SFT on B, its evaluation, " if _touches_sft_on_b(changed) else "") + "then DPO on P"
    elif _touches_sft_on_b(changed):
        redo = "iteration 1's SFT on B, its evaluation, then DPO on P"
    elif _after_search_2(changed) and not all(_free(k) for k in changed):
        redo = "iteration 2's SFT on B"
    elif _later_only(changed) and not all(_free(k) for k in changed):
        redo = "iteration 2"
    else:
        redo = "iteration 1's DPO on P" if stale else "nothing"
    then = f"redoes {redo} and the stages after it"
    if EXTENDS in changed:
        added = range(before.loop.iterations + 1, after.loop.iterations + 1)
        more = f"iteration {added[0]}" if len(added) == 1 else \
            f"iterations {added[0]}-{added[-1]}"
        then = f"runs {more}" if redo == "nothing" else f"{then}, then {more}"
    say(f"branched {source} -> {out} ({what}); `mctsep run --resume {out}` {then}")
    return changed


def _fetch(source: Path, staging: Path) -> None:
    """The source's files (no hidden ones: locks, pending stages, checkpoints) into staging."""
    if is_archive(source):
        unpack(source, staging, link=False)  # another run: it must never pack over its source
        return
    shutil.copytree(source, staging, ignore=shutil.ignore_patterns(".*"))


def _record_settings(root: Path, now: dict[str, Any], changed: dict[str, Any]) -> None:
    """The folder's recorded settings with the changed keys' new values, so that ``mctsep run
    --resume`` accepts the branch (keys run settings leave out stay out). A folder without
    them is left so: ``mctsep run --resume`` records its settings when it first claims it."""
    recorded = read_settings(root)
    if recorded is None:
        return
    for key in changed:
        if key in now:
            recorded["settings"][key] = now[key]
    write_json(root / SETTINGS_FILE, recorded, indent=1)
