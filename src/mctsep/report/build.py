"""``build_report``: a run folder -> ``report.html`` + ``plots/*.png`` + ``trees/*.html``.

Everything is derived from the run's files (layout.py) and nothing else, so the report can be
rebuilt at any moment of a run, from a copy of the folder, on a machine without a model. Every
output is written atomically, so a browser refreshing during a rebuild never sees half a page.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mctsep import __version__
from mctsep.core.atomic import atomic_open
from mctsep.evaluate.tables import (
    comparison_table,
    markdown_table,
    summary_cells,
    summary_columns,
)
from mctsep.reference import LIVE, row_label
from mctsep.report.data import Iteration, ReferenceRun, Run, Stage, load_run
from mctsep.report.html import esc, markdown_to_html, note, page, parse_markdown_table, table
from mctsep.report.html import yes_no as yn
from mctsep.report.plots import Plot, draw_all
from mctsep.report.tree_page import render_tree_page, tree_facts
from mctsep.search.tree import frames_folder

SECTIONS = (("status", "Run status"), ("evaluation", "Evaluation"), ("data", "B and P"),
            ("training", "Training"), ("cost", "Search cost"), ("trees", "Search trees"),
            ("config", "Config"))
# the "w/o B" ablation's name in the training tables: iteration 1's P, trained from iter_0
WITHOUT_B = "w/o B (from iter_0)"


def build_report(run_dir: Path) -> Path:
    """Write the report of ``run_dir`` and return the path of ``report.html``.

    Raises ``ConfigError`` when ``run_dir`` is missing or is not a run folder.
    """
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    plots = draw_all(run, run_dir / "plots")
    trees = write_tree_pages(run)
    body = "\n".join([
        _header(run),
        _status(run),
        _evaluation(run, plots["eval"]),
        _data(run, plots["yield"]),
        _training(run, plots["sft"], plots["dpo"]),
        _cost(run, plots["cost"]),
        _trees(trees),
        _config(run),
    ])
    out = run_dir / "report.html"
    write_page(out, page(f"mctsep report: {run_dir.name}", body))
    return out


def write_page(path: Path, text: str) -> None:
    with atomic_open(path) as fh:
        fh.write(text)


def tree_page_name(iteration: Iteration, tree_path: Path) -> str:
    return f"{iteration.name}__{tree_path.stem}.html"


def frames_href(tree_path: Path, data: dict[str, Any], pages: Path) -> str | None:
    """The URL, from a page in ``pages``, of the frames folder a tree file names (None: the
    tree has no frames), so the page shows the run's own PNG files."""
    folder = frames_folder(tree_path, data)
    if folder is None:
        return None
    return Path(os.path.relpath(folder.absolute(), pages.absolute())).as_posix()


def write_tree_pages(run: Run) -> list[dict[str, Any]]:
    """One page per saved tree under ``<run>/trees/``; the rows of the report's tree index."""
    rows = []
    for it in run.iterations:
        for path in it.trees:
            name = tree_page_name(it, path)
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
                if not isinstance(data, dict):
                    raise ValueError(f"a JSON {type(data).__name__}, not a tree")
                facts = tree_facts(data)
                page_html = render_tree_page(data, f"{it.name} / {path.stem}",
                                             frames=frames_href(path, data, run.root / "trees"))
            except (OSError, ValueError, TypeError, AttributeError, KeyError) as exc:
                run.problems.append(f"could not read {path.relative_to(run.root)}: {exc}")
                continue
            write_page(run.root / "trees" / name, page_html)
            rows.append({"iteration": it.name, "task": path.stem, "href": f"trees/{name}",
                         **facts})
    return rows


# --- sections -------------------------------------------------------------------------------


def _section(key: str, *content: str) -> str:
    title = dict(SECTIONS)[key]
    return f"<section id=\"{key}\"><h2>{esc(title)}</h2>\n" + "\n".join(content) + "</section>"


def _figure(plot: Plot) -> str:
    if plot.path is None:
        return note(plot.note)
    caption = f"<figcaption>{esc(plot.note)}</figcaption>" if plot.note else ""
    src = f"plots/{plot.path.name}"
    return (f"<figure><img src=\"{esc(src)}\" alt=\"{esc(plot.title)}\">"
            f"{caption}</figure>")


def _header(run: Run) -> str:
    when = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    toc = "".join(f"<a href=\"#{k}\">{esc(t)}</a>" for k, t in SECTIONS)
    out = [f"<h1>MCTS-EP run report: {esc(run.root.name)}</h1>",
           f"<p class=\"sub\">{esc(run.root.resolve())} &middot; generated {when} by mctsep "
           f"{esc(__version__)} &middot; rebuild with <code>mctsep report {esc(run.root)}</code>"
           "</p>",
           f"<nav class=\"toc\">{toc}</nav>"]
    out += [f"<p class=\"warn\">{esc(p)}</p>" for p in run.problems]
    return "\n".join(out)


def _status(run: Run) -> str:
    """What exists for each stage: a partial run shows where it stopped."""
    rows = [[esc(stage.label), yn(stage.report is not None), *_stage_files(run, stage)]
            for stage in run.stages]
    return _section("status", table(
        ["stage", "eval.json", "search", "sft_log", "dpo_log", "preference", "trees"], rows,
        raw=True, css="marks"))


def _stage_files(run: Run, stage: Stage) -> list[str]:
    """The search, sft_log, dpo_log, preference and trees marks of one status row.

    An iteration's files go on its final stage's row; the row of its evaluation after SFT on B
    shows only that eval.json, so no file is counted twice. The "w/o B" row shows its own DPO's
    files (ablation/without_b/): it searched nothing and trained on no B.
    """
    if stage.without_b:
        ablation = run.without_b
        logged = ablation is not None and ablation.dpo_log is not None
        measured = ablation is not None and ablation.preference is not None
        return ["-", "-", yn(logged), yn(measured), "-"]
    it = next((i for i in run.iterations if i.index == stage.iteration), None)
    if it is None or stage.before_dpo:
        return ["-"] * 5
    sft = yn(it.sft_log is not None)
    if it.index == 0:  # iter_0 (imitation only): no search, no DPO
        return ["-", sft, "-", "-", "-"]
    return [yn(it.summary is not None or bool(it.trees)), sft, yn(it.dpo_log is not None),
            yn(it.preference is not None), str(len(it.trees))]


def _evaluation(run: Run, plot: Plot) -> str:
    """The plot, each stage's table and the comparison with the paper. Where the demo evaluated
    a reference run (``run.references``), its table as the demo printed it comes first, and the
    reference's stages follow the run's own, named as its rows are there."""
    parts = [_figure(plot)]
    # (title, name in the comparison, stage): the run's own, then the references'
    stages = [(s.label, f"mctsep {s.label}", s) for s in run.evaluated()]
    beside = [(name, name, s) for ref in run.references for name, s in _reference_rows(ref)]
    if beside:
        parts.append(_beside_reference(run))
    stages += beside
    if not stages:
        return _section("evaluation", *parts)
    for title, _, stage in stages:
        parts.append(f"<h3>{esc(title)}</h3>")
        parts.append(markdown_to_html(markdown_table(stage.report)))  # type: ignore[arg-type]
    parts.append("<h3>Comparison with the paper (Tables 1-2)</h3>")
    parts.append(_comparison([(name, s.report) for _, name, s in stages], *run.published()))
    return _section("evaluation", *parts)


def _reference_rows(ref: ReferenceRun) -> list[tuple[str, Stage]]:
    """A reference run's evaluated stages, each named as the demo's table names its row."""
    return [(row_label(ref.label, s.summary), s) for s in ref.run.evaluated()]


def _beside_reference(run: Run) -> str:
    """The table ``mctsep demo`` printed beside a reference run: this demo's evaluated stages as
    "this demo: ...", then each reference's as "reference run (...): ..." (the labels come from
    mctsep.reference, as the demo's do, so a row reads the same in the terminal and here),
    with the demo's evaluation columns. Reward columns lead where this run's headline is the
    reward; a reference whose files do not lead with it shows "-" there, as the demo's table."""
    reward = run.metric == "reward"
    header = list(summary_columns(reward))
    rows = [[row_label(LIVE, s.summary), *summary_cells(s.report["overall"], reward)]
            for s in run.evaluated()]
    for ref in run.references:
        shows_reward = ref.run.metric == "reward"
        rows += [[name, *summary_cells(s.report["overall"], reward, shows_reward)]
                 for name, s in _reference_rows(ref)]
    where = ", ".join(f"{ref.folder}/" for ref in run.references)
    runs = "runs" if len(run.references) > 1 else "run"
    return (f"<h3>This demo beside the reference {runs}</h3>" + table(header, rows)
            + note(f"As mctsep demo printed it. The reference rows are a committed run's "
                   "adapters, evaluated by this demo on its own tasks with its own evaluation "
                   f"(files: {where}). |B|, |P| and held-out preference accuracy of this run's "
                   "iterations: sections B and P, and Training."))


def _comparison(stages: list[tuple[str, Any]], published: Any = (),
                published_split: str = "") -> str:
    """Every stage's rows (its name in the table, its report), then the published rows once
    (``evaluate.comparison_table``).

    Model, split, attempts and step cap go under the method's name, in small type: as separate
    columns they push the per-type numbers off a laptop screen.
    """
    paper_methods = {r["method"] for r in published}
    header: list[str] = []
    ours: list[list[str]] = []
    paper: list[list[str]] = []
    for method, report in stages:
        header, rows = parse_markdown_table(
            comparison_table(report, method, published, published_split).splitlines())
        ours += [r for r in rows if r[0] not in paper_methods]
        paper = [r for r in rows if r[0] in paper_methods]
    body = []
    previous = None
    for method, model, split, attempts, cap, metric, *values in ours + paper:
        cell = f"<strong>{esc(method)}</strong>"
        if method != previous:
            cell += (f"<div class=\"small\">{esc(model)} &middot; {esc(split)} &middot; "
                     f"attempts: {esc(attempts)} &middot; step cap: {esc(cap)}</div>")
        previous = method
        body.append([cell, esc(metric), *(esc(v) for v in values)])
    classes = ["ours"] * len(ours) + [""] * len(paper)
    return (table([header[0], header[5], *header[6:]], body, classes, raw=True)
            + note(f"Paper rows: {published_split or 'as published'}; model and attempts "
                   "under each method's name. Ours: one greedy attempt per task on the split "
                   "named in each row."))


def _data(run: Run, plot: Plot) -> str:
    rows = []
    for it in run.iterations:
        s = it.summary or []
        if not s and it.b is None and it.expert_rows is None and it.sft_rows is None:
            continue
        rows.append([
            it.name, len(s) if s else "-",
            sum(bool(t.get("success_found")) for t in s) if s else "-",
            sum(bool(t.get("won")) for t in s) if s else "-",
            _opt(it.b), _opt(it.p), _opt(it.sft_rows), _opt(it.dpo_rows), _opt(it.expert_rows),
        ])
    parts = [_figure(plot)]
    if rows:
        parts.append(table(["iteration", "tasks searched", "success found", "episode won",
                            "|B|", "|P|", "SFT rows", "DPO rows", "expert SFT rows"], rows))
    return _section("data", *parts)


def _training(run: Run, sft: Plot, dpo: Plot) -> str:
    parts = [_figure(sft), _figure(dpo)]
    trained = [(it.name, it.sft_log, it.dpo_log, it.preference) for it in run.iterations]
    if (ablation := run.without_b) is not None:  # its DPO beside iteration 1's
        trained.append((WITHOUT_B, None, ablation.dpo_log, ablation.preference))
    rows = [[name, _last(sft_log, "loss"), _steps(sft_log), _last(dpo_log, "loss"),
             _last(dpo_log, "rewards/margins"), _last(dpo_log, "rewards/accuracies"),
             _steps(dpo_log)]
            for name, sft_log, dpo_log, _ in trained if sft_log is not None or dpo_log is not None]
    if rows:
        parts.append("<h3>Last logged values</h3>")
        parts.append(table(["iteration", "SFT loss", "SFT steps", "DPO loss", "DPO margin",
                            "DPO accuracy", "DPO steps"], rows))
    prefs = [(name, pref) for name, _, _, pref in trained if pref]
    if prefs:
        parts.append("<h3>Held-out preference accuracy (before / after DPO)</h3>")
        parts.append(table(
            ["iteration", "DPO train rows", "held-out rows", "accuracy before",
             "accuracy after", "per-token accuracy before", "per-token accuracy after",
             "margin before", "margin after", "margins against"],
            [[name, *(_opt(pref.get(k)) for k in ("train_rows", "rows")),
              *(_g(pref, w, k) for k in ("accuracy", "normalized_accuracy", "margin")
                for w in ("before", "after")),
              # pi_ref: DPO's own since 2026-12-23; files written before name none (the base)
              _margin_reference(pref.get("margin_reference", "base"))]
             for name, pref in prefs]))
    else:
        parts.append(note("No preference.json yet: held-out preference accuracy not shown."))
    return _section("training", *parts)


def _margin_reference(reference: str) -> str:
    return "base model" if reference == "base" else "start adapter"


def _cost(run: Run, plot: Plot) -> str:
    parts = [_figure(plot)]
    rows = []
    for it in run.iterations:
        if not it.summary:
            continue
        n = len(it.summary)

        def mean(key: str, s: list[dict[str, Any]] = it.summary) -> str:
            values = [float(t[key]) for t in s if isinstance(t.get(key), int | float)]
            return f"{sum(values) / len(values):.1f}" if values else "-"

        total = sum(float(t.get("seconds", 0) or 0) for t in it.summary)
        rows.append([it.name, n, mean("seconds"), f"{total / 3600:.2f}", mean("env_steps"),
                     mean("policy_calls"), mean("nodes"),
                     sum(bool(t.get("resumed")) for t in it.summary)])
    if rows:
        parts.append(table(["iteration", "tasks", "s / task", "total hours", "env steps / task",
                            "policy calls / task", "nodes / task", "resumed"], rows))
    return _section("cost", *parts)


def _trees(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return _section("trees", note("No saved trees yet (iter_<i>/search/trees/*.json)."))
    body = [[
        esc(r["iteration"]), f"<a href=\"{esc(r['href'])}\">{esc(r['task'])}</a>",
        esc(r["type"]), yn(r["won"]), str(r["moves"]), str(r["nodes"]), str(r["max_depth"]),
        str(r["won_nodes"]), _critic(r), "-" if r["seconds"] is None else f"{r['seconds']:.1f}",
    ] for r in rows]
    return _section("trees", table(["iteration", "task", "type", "won", "moves", "nodes",
                                    "depth", "won nodes", "critic accepted / asked", "seconds"],
                                   body, raw=True))


def _critic(row: dict[str, Any]) -> str:
    accepted, rejected = row.get("critic_accepted"), row.get("critic_rejected")
    if accepted is None or rejected is None:
        return "-"
    return f"{accepted} / {accepted + rejected}"


def _config(run: Run) -> str:
    if run.config_text is None:
        return _section("config", note("No config.yaml in this run folder."))
    return _section("config", "<details class=\"cfg\"><summary>config.yaml</summary>"
                    f"<pre>{esc(run.config_text)}</pre></details>")


# --- small formatters -------------------------------------------------------------------------


def _opt(value: Any) -> str:
    return "-" if value is None else str(value)


def _last(log: list[dict[str, Any]] | None, key: str) -> str:
    values = [e[key] for e in log or [] if isinstance(e, dict)
              and isinstance(e.get(key), int | float)]
    return f"{values[-1]:.3f}" if values else "-"


def _steps(log: list[dict[str, Any]] | None) -> str:
    steps = [e["step"] for e in log or [] if isinstance(e, dict)
             and isinstance(e.get("step"), int | float)]
    return str(int(max(steps))) if steps else "-"


def _g(pref: dict[str, Any] | None, when: str, key: str) -> str:
    value = ((pref or {}).get(when) or {}).get(key)
    return f"{value:.3f}" if isinstance(value, int | float) else "-"
