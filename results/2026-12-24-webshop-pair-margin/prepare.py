"""A run folder that repeats the skip_idle run's DPO on P mined with ``search.pair_margin``.

    python results/2026-12-24-webshop-pair-margin/prepare.py [MARGIN [RUN]]

(defaults: 0.05 and runs/webshop_margin)

The search does not depend on the pair rule or its margin, so P is mined again from the skip_idle
run's own 200 trees and everything before DPO (expert SFT, the search, SFT on B) is that run's,
unchanged. The script unpacks its archive into RUN, deletes what DPO on P wrote and what came after
it (the DPO adapter and rows, the evaluation after DPO, the w/o B ablation), writes the margin into
the folder's config.yaml and settings.json (the one setting that differs, so that ``mctsep run
--resume`` accepts the folder), and replaces ``iter_1/search/dpo.jsonl`` and the trees' pair counts
in ``summary.json`` with the pairs the margin keeps. Then:

    mctsep run --resume RUN --only "iteration 1: DPO on P"
    mctsep run --resume RUN --only "iteration 1: eval after DPO"

The held-out split is a hash of the task name (``split_by_task``), so the held-out tasks are the
skip_idle run's wherever they still have pairs.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from mctsep.collect.writer import pairs_of
from mctsep.core.atomic import write_json
from mctsep.core.folder import SETTINGS_FILE, read_settings
from mctsep.core.layout import RunLayout
from mctsep.pipeline import load_config, save_config
from mctsep.search.tree import Tree
from mctsep.train.datasets import dpo_rows, write_jsonl

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parent / "2026-12-23-webshop-skip-idle" / "run"
TIMINGS_AFTER_DPO = ("iteration 1: DPO on P", "iteration 1: eval after DPO")


def main(margin: float, run: Path) -> None:
    if run.exists():
        sys.exit(f"{run} exists: remove it first, or pass another RUN folder")
    subprocess.run(["mctsep", "archive", "unpack", str(SOURCE), str(run)], check=True)
    layout = RunLayout(run)
    it = layout.iteration(1)
    # what DPO on P and every stage after it wrote (the w/o B ablation trains on its rows)
    for path in (layout.adapter(1), layout.eval(1), layout.without_b.parent,
                 it / "dpo_train.jsonl", it / "dpo_heldout.jsonl", it / "dpo_log.json",
                 it / "preference.json"):
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)
    timings = json.loads(layout.timings.read_text())
    write_json(layout.timings, {k: v for k, v in timings.items() if k not in TIMINGS_AFTER_DPO},
               indent=1)

    # the one setting that differs, in the config and in the settings `--resume` compares
    cfg = load_config(run)
    cfg = cfg.model_copy(update={"search": cfg.search.model_copy(update={"pair_margin": margin})})
    save_config(cfg, layout)
    settings = read_settings(run)
    settings["settings"]["search.pair_margin"] = margin
    write_json(run / SETTINGS_FILE, settings, indent=1)

    search = layout.search(1)
    trees = [Tree.load(p) for p in sorted((search / "trees").glob("*.json"))]
    by_task = {t.task.id: pairs_of(t, cfg.search) for t in trees}
    pairs = [p for ps in by_task.values() for p in ps]
    n = write_jsonl(search / "dpo.jsonl", dpo_rows(pairs, cfg.policy))
    summary = json.loads((search / "summary.json").read_text())
    for row in summary:
        row["pairs"] = len(by_task.get(row["task"], []))
    write_json(search / "summary.json", summary, indent=1)
    tasks = sum(1 for ps in by_task.values() if ps)
    print(f"P under pair_rule {cfg.search.pair_rule}, pair_margin {margin}: {n} pairs from "
          f"{tasks} of {len(trees)} trees -> {search / 'dpo.jsonl'}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.05,
         Path(sys.argv[2]) if len(sys.argv) > 2 else Path("runs/webshop_margin"))
