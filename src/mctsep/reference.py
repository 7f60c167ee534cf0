"""A committed reference run's adapters, evaluated beside the demo's own mini-iteration.

Why: the demo proves every stage runs, but one small iteration on 2 searched tasks cannot show
what MCTS-EP does; the reference runs (issue #19: ``results/<date>-<env>-reference/run``, an
archive made by ``mctsep.archive``, or the branch of it the folder's ``HEADLINE`` names) can.
Evaluating their adapters after expert SFT and their final one (``final_adapter``) on the
demo's own tasks, with the demo's own evaluation, puts the measured
effect in the demo's table within its time budget, each row labelled with where it came from:
"this demo: ..." or "reference run (results/...): ...".

Only the two adapters are unpacked (a few megabytes of a run that also holds trees and rows),
into ``<demo>/reference/<name>/iter_<i>/adapter`` or ``adapter_sft`` (a ``RunLayout``, so the
run-summary code reads
their evaluations as it reads any run's, and ``mctsep report`` shows their rows beside the demo's,
named by the functions here as the printed table names them). A reference is used only where
its adapters fit the demo: trained on the demo's environment (ALFWorld's also play the generated
games: same engine, same prompts) in the same observation mode, on the same base model;
otherwise the demo says in one line why it leaves it out.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.table import Table

from mctsep.archive import (
    ADAPTER_FILE,
    CONFIG_FILE,
    MANIFEST,
    ArchiveError,
    is_archive,
    stored_path,
    unpack,
    unpack_folder,
)
from mctsep.config import DEFAULT_MODEL, RunConfig
from mctsep.core.errors import UserError
from mctsep.core.files import read_json
from mctsep.core.layout import RunLayout

if TYPE_CHECKING:  # the pipeline (and its training imports) loads only where a run does
    from mctsep.pipeline import Pipeline

Say = Callable[[str], None]

LIVE = "this demo"  # how the table names the demo's own rows beside a reference run's
FOLDER = "reference"  # <demo run>/reference/<name>/: the unpacked adapters and their evaluations
HEADLINE = "HEADLINE"  # results/<date>-<env>-reference/HEADLINE: the archive the demo leads with
# The environments whose adapters play an environment's games: its own first, then those on the
# same engine with the same prompts (ALFWorld's real games train what the generated ones test).
TRAINED_ON: dict[str, tuple[str, ...]] = {"generated": ("generated", "alfworld")}
# Policy settings that shape the prompt an adapter was trained on: a reference played with
# other ones is still evaluated (on the demo's settings, as its own rows are), with a note.
PROMPT_FIELDS = ("list_candidates", "history_window", "history_tokens", "system_prompt")


class ReferenceSkipped(Exception):
    """A reference run whose adapters cannot stand beside the demo's; the message says why."""


@dataclass(frozen=True)
class Adapted:
    """One trained adapter of a run: iteration ``iteration``'s final one (``iter_<i>/adapter``:
    after DPO, or expert SFT's for 0) or, ``before_dpo``, its SFT on B's (``adapter_sft``)."""

    iteration: int
    before_dpo: bool = False

    @property
    def folder(self) -> str:
        return f"iter_{self.iteration}/{'adapter_sft' if self.before_dpo else 'adapter'}"

    def adapter(self, layout: RunLayout) -> Path:
        i = self.iteration
        return layout.adapter_sft(i) if self.before_dpo else layout.adapter(i)

    def eval(self, layout: RunLayout) -> Path:
        i = self.iteration
        return layout.eval_sft(i) if self.before_dpo else layout.eval(i)

    def name(self, carried_sft: bool = False) -> str:
        return stage_name(self.iteration, before_dpo=self.before_dpo, carried_sft=carried_sft)


@dataclass(frozen=True)
class Reference:
    archive: Path  # the folder holding ARCHIVE.json
    name: str  # how rows name it: results/<date>-<env>-reference (or .../<its archive>)
    slug: str  # its folder under <demo>/reference/
    env: str  # the environment it was trained on
    played_on: str  # the demo's environment
    adapters: tuple[Adapted, ...]  # to evaluate: expert SFT's and the run's final one
    carried_sft: bool = False  # its loop.carry is after_sft_on_b (stage_name says so)

    @property
    def iterations(self) -> tuple[int, ...]:
        return tuple(a.iteration for a in self.adapters)

    @property
    def label(self) -> str:
        """Where a row came from, and on which games it was trained when not the demo's."""
        return label_of(self.name, self.env, self.played_on)

    def folder(self, demo_root: Path) -> Path:
        return Path(demo_root) / FOLDER / self.slug


def label_of(name: str, env: str, played_on: str) -> str:
    """How rows name a reference run ``name`` (its results folder) trained on ``env`` games and
    played on the demo's ``played_on``: one function for the demo's table, the eval.json files
    it writes (meta.stage) and the report, so a row is named alike wherever it is read."""
    trained = "" if env == played_on else f", trained on {env} games"
    return f"reference run ({name}{trained})"


def stage_name(iteration: int | None, before_dpo: bool = False, without_b: bool = False,
               carried_sft: bool = False) -> str:
    """A stage as the run's summary names it: what the policy had been through. The one naming
    of the demo's table, the report's and a reference's evaluations (an adapter after expert SFT
    or after MCTS-EP iteration i), so "this demo: X" and "reference run (...): X" match.
    ``carried_sft``: the run's ``loop.carry`` is ``after_sft_on_b``, so an iteration after the
    first started from the previous one's SFT on B, not its DPO, and the name says so."""
    if iteration is None:
        return "base model"
    if iteration == 0:
        return "after expert SFT"
    if without_b:
        return f"after DPO on P only, iteration {iteration} (w/o B)"
    carried = f", from iteration {iteration - 1}'s SFT on B" if carried_sft and iteration > 1 \
        else ""
    if before_dpo:
        return f"after SFT on B, iteration {iteration} (w/o DPO){carried}"
    return f"after MCTS-EP iteration {iteration}{carried}"


def row_label(source: str, stage: str) -> str:
    """A row of the demo's table beside a reference: ``source`` (LIVE or a reference's label),
    then the stage's name."""
    return f"{source}: {stage}"


def recorded_label(slug: str, said: Iterable[tuple[str, object]], played_on: str | None) -> str:
    """The label the demo gave the reference it evaluated into ``<demo>/reference/<slug>/``,
    for a report drawn later from the folder alone. ``said``: (``stage_name`` of a stage, the
    ``meta.stage`` its eval.json recorded, ``row_label(label, stage_name)``), which holds the
    label exactly, wherever the archive was found. Files that do not record it (none holds a
    string ending in their stage's name) are named as a committed reference would be:
    ``results/<slug>``, trained on the ``<date>-<env>-reference`` slug's environment."""
    for stage, recorded in said:
        suffix = row_label("", stage)
        if isinstance(recorded, str) and recorded.endswith(suffix) and recorded != suffix:
            return recorded.removesuffix(suffix)
    env = slug.removesuffix("-reference").rpartition("-")[2] if slug.endswith("-reference") \
        else None
    demo_env = played_on or env or ""
    return label_of(f"results/{slug}", env or demo_env, demo_env)


def trained_on(env: str) -> tuple[str, ...]:
    return TRAINED_ON.get(env, (env,))


def search_roots() -> list[Path]:
    """Where committed results may lie: the repository around the working folder (the demo runs
    from the checkout, ``./dev.sh demo``), then the checkout this package is installed from (an
    editable install; a wheel's site-packages holds no results/)."""
    roots: list[Path] = []
    cwd = Path.cwd().resolve()
    for folder in (cwd, *cwd.parents):
        if (folder / "results").is_dir():
            roots.append(folder)
            break
    checkout = Path(__file__).resolve().parents[2]  # src/mctsep/reference.py -> the checkout
    if (checkout / "results").is_dir() and checkout not in roots:
        roots.append(checkout)
    return roots


def headline_archive(results: Path) -> Path:
    """The archive a reference's results folder leads with: the one its ``HEADLINE`` file
    names (the chain the README's headline row came from, e.g. a branch of the run that
    measured better), else its ``run/``. Why a file: the run's own final stage need not be its
    best (results/2026-12-24-alfworld-reference: iteration 1 after DPO 0.39, five passes of SFT
    on B 0.54), and which one a newcomer sees first is the results folder's call."""
    pointer = Path(results) / HEADLINE
    if not pointer.is_file():
        return Path(results) / "run"
    lines = [ln.strip() for ln in pointer.read_text().splitlines()]
    named = next((ln for ln in lines if ln and not ln.startswith("#")), "")
    archive = Path(results) / named
    if not named or Path(named).is_absolute() or ".." in Path(named).parts \
            or not is_archive(archive):
        raise ArchiveError(f"{pointer}: names {named!r}, not an archive folder beside it (no "
                           f"{MANIFEST} there): write the folder's name, e.g. run")
    return archive


def find_archive(env: str, roots: Iterable[Path] | None = None) -> Path | None:
    """The newest ``results/<date>-<source>-reference/`` folder's headline archive under
    ``roots`` for the demo's environment ``env`` (its own environment's before another's; dates
    sort by name)."""
    roots = search_roots() if roots is None else list(roots)
    for source in trained_on(env):
        found: dict[Path, Path] = {}
        for root in roots:
            for folder in Path(root).glob(f"results/*-{source}-reference"):
                if is_archive(folder / "run") or (folder / HEADLINE).is_file():
                    found.setdefault(folder.resolve(), folder)
        if found:
            return headline_archive(max(found.values(), key=lambda f: f.name))
    return None


def archive_of(path: Path) -> Path:
    """The archive ``--reference PATH`` names: the folder holding ARCHIVE.json, that file, or
    a results folder (its headline archive: ``HEADLINE``'s, else ``run/``)."""
    path = Path(path)
    if (path / HEADLINE).is_file():
        return headline_archive(path)
    for candidate in (path, path.parent if path.name == MANIFEST else None, path / "run"):
        if candidate is not None and is_archive(candidate):
            return candidate
    raise ArchiveError(f"--reference {path}: not a reference run's archive (no {MANIFEST} in it "
                       f"or in its run/): pass results/<date>-<env>-reference/run")


def shown(archive: Path, roots: Sequence[Path] = ()) -> str:
    """How rows name a reference: its results folder (``run/``'s parent), relative to the root
    it was found under or the working folder where it lies within one."""
    folder = archive.parent if archive.name == "run" else archive
    for root in (*roots, Path.cwd()):
        try:
            return folder.resolve().relative_to(Path(root).resolve()).as_posix()
        except ValueError:
            continue
    return str(folder)


def _model_name(model: str | None) -> str:
    """A base model as adapters and configs name it, comparable across machines: the folder's
    (or hub id's) last part, case folded (the embedded default is converted into a folder named
    smollm2-135m-instruct; PEFT records the path it was trained from)."""
    return Path(str(model or DEFAULT_MODEL).rstrip("/")).name.casefold()


def _adapters(files: dict[str, Any]) -> list[Adapted]:
    """The adapters whose weights and config the archive holds, in training order."""
    found = []
    for rel in files:
        parts = rel.split("/")
        if len(parts) == 3 and parts[1] in ("adapter", "adapter_sft") and parts[2] == ADAPTER_FILE:
            suffix = parts[0].removeprefix("iter_")
            if suffix.isdigit() and f"{parts[0]}/{parts[1]}/{CONFIG_FILE}" in files:
                found.append(Adapted(int(suffix), before_dpo=parts[1] == "adapter_sft"))
    return sorted(found, key=lambda a: (a.iteration, not a.before_dpo))  # SFT on B, then DPO


def final_adapter(trained: Sequence[Adapted], carried_sft: bool) -> Adapted | None:
    """The run's final policy among its ``trained`` adapters: its last iteration's, after DPO
    (the paper), or after SFT on B where the run carries that one on (``loop.carry:
    after_sft_on_b``) or the iteration trained no DPO (a branch measuring SFT on B, a run
    between its stages). None before iteration 1 has trained one."""
    later = [a for a in trained if a.iteration > 0]
    if not later:
        return None
    last = max(a.iteration for a in later)
    mine = {a.before_dpo: a for a in later if a.iteration == last}
    if carried_sft and True in mine:
        return mine[True]
    return mine.get(False, mine.get(True))


def open_reference(archive: Path, cfg: RunConfig, name: str, say: Say | None = None) -> Reference:
    """The reference run in ``archive`` as the demo ``cfg`` will evaluate it; raises
    ReferenceSkipped naming why its adapters do not fit (environment, mode, base model, none
    trained yet). Reads only the manifest, config.yaml and the adapters' configs."""
    from mctsep.envs import registry
    from mctsep.pipeline import load_config

    try:
        files: dict[str, Any] = read_json(archive / MANIFEST, dict)["files"]
        ref = load_config(archive)
    except (UserError, OSError, KeyError, TypeError) as exc:
        raise ReferenceSkipped(f"reference run {name} left out: its archive does not read "
                               f"({exc})") from exc
    env, demo_env = ref.env.name, cfg.env.name
    if env not in trained_on(demo_env):
        raise ReferenceSkipped(f"reference run {name} left out: trained on {env}, the demo "
                               f"plays {demo_env}")
    try:
        modes = registry.get(env).mode(ref.env.mode), registry.get(demo_env).mode(cfg.env.mode)
    except UserError as exc:
        raise ReferenceSkipped(f"reference run {name} left out: {exc}") from exc
    if modes[0] != modes[1]:
        raise ReferenceSkipped(f"reference run {name} left out: trained on {modes[0]} "
                               f"observations, the demo plays {modes[1]} ones")
    trained = _adapters(files)
    if Adapted(0) not in trained:
        raise ReferenceSkipped(f"reference run {name} left out: its archive holds no adapter "
                               "after expert SFT (iter_0/adapter) yet")
    carried = ref.loop.carry == "after_sft_on_b"
    final = final_adapter(trained, carried)
    adapters = (Adapted(0),) if final is None else (Adapted(0), final)
    demo_model = cfg.policy.model or DEFAULT_MODEL
    if ref.policy.backend != cfg.policy.backend:
        raise ReferenceSkipped(f"reference run {name} left out: trained on the "
                               f"{ref.policy.backend} backend, the demo runs {cfg.policy.backend}")
    for adapted in adapters:
        stored = stored_path(archive, files[f"{adapted.folder}/{CONFIG_FILE}"])
        try:
            base = read_json(stored, dict).get("base_model_name_or_path")
        except (UserError, OSError) as exc:  # damaged, or missing from an incomplete checkout
            raise ReferenceSkipped(f"reference run {name} left out: {exc}") from exc
        base = base or ref.policy.model or DEFAULT_MODEL
        if _model_name(base) != _model_name(demo_model):
            raise ReferenceSkipped(f"reference run {name} left out: its adapters were trained on "
                                   f"{base}, the demo runs {demo_model}")
    if say is not None:
        mine, theirs = cfg.policy.model_dump(), ref.policy.model_dump()
        for key in PROMPT_FIELDS:
            if mine[key] != theirs[key]:
                say(f"note: reference run {name} was trained with policy.{key}={theirs[key]!r}; "
                    f"the demo plays it with {mine[key]!r}, as its own stages")
    slug = archive.parent.name if archive.name == "run" else archive.name
    return Reference(archive, name, slug, env, demo_env, adapters, carried)


def plan_reference(cfg: RunConfig, explicit: Path | None = None, say: Say = print,
                   roots: Sequence[Path] | None = None) -> Reference | None:
    """The reference run the demo ``cfg`` evaluates beside its own stages (``explicit``:
    ``--reference PATH``; default: the newest committed one), or None with one line saying why
    there is none. Cheap (no model, no episode), so the demo says it before its long stages."""
    roots = search_roots() if roots is None else list(roots)
    if explicit is not None:
        archive = archive_of(explicit)
    else:
        found = find_archive(cfg.env.name, roots)
        if found is None:
            where = " or ".join(f"results/<date>-{e}-reference/run" for e in trained_on(
                cfg.env.name))
            say(f"no reference run is committed yet ({where}): the table shows this demo's "
                "stages only")
            return None
        archive = found
    name = shown(archive, roots)
    try:
        ref = open_reference(archive, cfg, name, say)
    except ReferenceSkipped as exc:
        say(str(exc))
        return None
    names = " and ".join(a.name(ref.carried_sft) for a in ref.adapters)
    say(f"{ref.label}: its adapters {names} are evaluated on the same tasks after this demo's "
        "own stages")
    return ref


def evaluate_reference(pipeline: Pipeline, ref: Reference) -> Path:
    """Unpack ``ref``'s adapters into the demo's folder and evaluate each with the demo's own
    ``Pipeline.evaluate`` (same tasks, same cap, same policy settings; a finished evaluation is
    skipped on resume), as timed stages. Returns the reference's folder, a RunLayout."""
    layout = RunLayout(ref.folder(pipeline.layout.root))
    # the reference's config.yaml beside its adapters, so its table names stages as the run
    # did (loop.carry: "after MCTS-EP iteration 2, from iteration 1's SFT on B")
    unpack(ref.archive, layout.root, only=layout.config.name, link=False)
    for adapted in ref.adapters:
        what = row_label(ref.label, adapted.name(ref.carried_sft))  # meta.stage
        adapter = unpack_folder(ref.archive, adapted.folder, adapted.adapter(layout))
        pipeline.stage(f"eval: {what}", pipeline.evaluate, adapter, adapted.eval(layout), what)
    return layout.root


def with_reference_rows(live: Table, *references: tuple[str, Table]) -> Table:
    """The demo's table: its own rows as "this demo: ...", then each reference run's as
    "<label>: ..." (``references``: (label, its table) pairs). All tables come from the same
    run-summary code, so a cell is taken by its column's header ("-" where a reference's table
    has no such column)."""
    table = Table(title=live.title)
    headers = [str(c.header) for c in live.columns]
    for column in live.columns:
        table.add_column(column.header, justify=column.justify)
    for source, rows in ((LIVE, live), *references):
        cells = {str(c.header): [str(v) for v in c.cells] for c in rows.columns}
        for r in range(rows.row_count):
            row = [cells[h][r] if h in cells else "-" for h in headers]
            row[0] = row_label(source, row[0])
            table.add_row(*row)
    return table
