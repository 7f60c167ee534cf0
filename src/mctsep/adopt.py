"""A new run that starts from another run's finished phase 1 (``mctsep run --imitation-from``).

Why: phase 1 (D_expert, expert SFT, its evaluation, and the base model's evaluation) reads
nothing the search or DPO settings change, and on a 2-core CPU it is hours of a WebShop run
(expert SFT 154 min and its evaluation 56 min in results/2026-12-20-webshop-uniform). A run that
changes only how the search or DPO behave (``search.skip_idle``, ``search.c_puct``, ...) can
take those stages from a run that already has them, so the comparison between the two runs
differs in the changed setting alone, and the hours go to the stages that differ.

Adoption copies ``iter_0/`` (D_expert, the expert-SFT adapter and log, its evaluation) and
``eval_base/`` (as far as it got: an evaluation resumes episode by episode) from a run folder or
an archive, after checking that the two runs' recorded settings agree on every key phase 1
reads (``PHASE1_IGNORES`` lists the keys it does not read; a key added later is compared, so a
new setting is never silently assumed irrelevant). The source and the wall time its stages took
are recorded in ``adopted.json``, which the timings table reads; ``iter_0/`` is renamed into
place last, so a killed adoption is redone on resume from the recorded source.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mctsep.archive import is_archive, unpack
from mctsep.config import RunConfig
from mctsep.config.loading import INTRODUCED
from mctsep.core.atomic import write_json
from mctsep.core.errors import UserError
from mctsep.core.files import read_json
from mctsep.core.folder import SETTINGS_FILE, difference, flatten
from mctsep.core.layout import RunLayout

ADOPTED = "adopted.json"
# What is copied: phase 1's folder and the base model's evaluation, plus what the check reads.
FOLDERS = ("iter_0", "eval_base")
FILES = (SETTINGS_FILE, "timings.json")
# The stages whose wall time the source spent (names as pipeline.Pipeline.run gives them).
STAGES = ("D_expert", "expert SFT", "eval: after expert SFT", "eval: base model")
# Settings only the DPO stages read (how P is split and trained on); mctsep.branch changes these.
DPO_ONLY = (
    "train.dpo_learning_rate", "train.dpo_epochs", "train.beta", "train.loss_type",
    "train.rpo_alpha", "train.reference", "train.precompute_reference", "train.vision_dpo",
    "loop.heldout_fraction",
)
# Settings phase 1 does not read: the search (but the actions it never takes, which D_expert
# leaves out too), where the run runs, the loop's later stages, and the DPO-only keys.
PHASE1_IGNORES = (
    "search.", "parallel.", "loop.iterations", "loop.search_split", "loop.search_tasks",
    "loop.unseen_search_tasks", "loop.eval_sft_on_b", "loop.eval_without_b",
    "loop.eval_base", "loop.eval_base_last", "loop.carry", "loop.b_scope", "loop.lr_decay",
    "policy.critic_question",
    *DPO_ONLY, "train.b_epochs", "train.logging_steps", "train.threads",
)
PHASE1_READS = ("search.exclude_actions",)


class AdoptError(UserError):
    """A source that has no finished phase 1, or one made with settings phase 1 reads."""


def ignored(key: str) -> bool:
    """True for a flattened settings key phase 1 does not read."""
    return key not in PHASE1_READS and any(
        key.startswith(p) if p.endswith(".") else key == p for p in PHASE1_IGNORES)


def phase1_settings(flat: dict[str, Any]) -> dict[str, Any]:
    """The flattened settings (``core.folder.flatten``) that phase 1 reads."""
    return {k: v for k, v in flat.items() if not ignored(k)}


def recorded_source(root: Path) -> Path | None:
    """The source a run adopted its phase 1 from (None: it ran its own)."""
    path = Path(root) / ADOPTED
    return Path(read_json(path, dict)["source"]) if path.is_file() else None


def adopted_seconds(root: Path) -> dict[str, float]:
    """Stage -> the wall seconds the source spent on it, for the stages this run adopted."""
    path = Path(root) / ADOPTED
    return dict(read_json(path, dict)["seconds"]) if path.is_file() else {}


def adopt_phase1(source: Path, root: Path, cfg: RunConfig,
                 say: Callable[[str], None] = print) -> bool:
    """Copy ``source``'s phase 1 into run folder ``root`` (False: ``root`` has its own already).

    ``cfg`` is the new run's config; the check compares it, as ``provenance.run_settings``
    records it, with the settings the source recorded."""
    from mctsep.provenance import run_settings

    source, layout = Path(source), RunLayout(root)
    if layout.adapter(0).is_dir():
        return False
    if layout.iteration(0).exists() and not (Path(root) / ADOPTED).is_file():
        raise AdoptError(f"{layout.iteration(0)} exists: this run began its own phase 1; adopt "
                         "one only into a new --out")
    staging = Path(root) / ".adopt.tmp"  # core.folder.is_temporary: removed if left by a kill
    shutil.rmtree(staging, ignore_errors=True)
    try:
        _fetch(source, staging)
        if not RunLayout(staging).adapter(0).is_dir():
            raise AdoptError(f"--imitation-from {source}: it has no finished expert SFT "
                             "(iter_0/adapter); finish its phase 1 first (mctsep run --resume "
                             f"{source})")
        _check(source, staging, flatten(run_settings(cfg)))
        timings = staging / "timings.json"
        spent = read_json(timings, dict) if timings.is_file() else {}
        base = staging / "eval_base"
        stages = [s for s in STAGES if s != "eval: base model" or base.is_dir()]
        if base.is_dir() and not layout.eval_base.exists():
            base.rename(layout.eval_base)
        write_json(Path(root) / ADOPTED, {
            "source": str(source), "stages": stages,
            "seconds": {s: float(spent[s]) for s in stages if s in spent},
        }, indent=1)
        (staging / "iter_0").rename(layout.iteration(0))  # the marker, last
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    say(f"phase 1 adopted from {source}: {', '.join(stages)} (their wall time, the source's, "
        "is in the timings table, marked)")
    return True


def _fetch(source: Path, staging: Path) -> None:
    """The folders and files adoption reads, from an archive or a run folder, into ``staging``."""
    if is_archive(source):
        for name in (*FOLDERS, *FILES):
            unpack(source, staging, only=name)
        return
    if not source.is_dir():
        raise AdoptError(f"--imitation-from {source}: no such run folder or archive")
    staging.mkdir(parents=True)
    hidden = shutil.ignore_patterns(".*")  # locks, pending stages: never someone's half-work
    for name in FOLDERS:
        if (source / name).is_dir():
            shutil.copytree(source / name, staging / name, ignore=hidden)
    for name in FILES:
        if (source / name).is_file():
            shutil.copy2(source / name, staging / name)


def _check(source: Path, staging: Path, now: dict[str, Any]) -> None:
    """Refuse a source whose recorded settings differ from ``now`` (flattened, as
    ``provenance.run_settings`` gives them) on a key phase 1 reads."""
    path = staging / SETTINGS_FILE
    if not path.is_file():
        raise AdoptError(f"--imitation-from {source}: it records no {SETTINGS_FILE}, so what its "
                         "phase 1 was made with cannot be checked; pass a folder `mctsep run` "
                         "made")
    recorded = read_json(path, dict)["settings"]  # flat already (core.folder.claim)
    implied = {k: v for k, v in INTRODUCED.items() if not ignored(k)}
    changed = difference(phase1_settings(recorded), phase1_settings(now), implied)
    if changed:
        more = f" and {len(changed) - 1} more" if len(changed) > 1 else ""
        raise AdoptError(f"--imitation-from {source}: its phase 1 was made with {changed[0]}"
                         f"{more}; phase 1 reads these, so run it anew (drop --imitation-from) "
                         "or set them as the source had them")
