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

import yaml

from mctsep.pipeline import load_config
from mctsep.search.extract import preference_pairs
from mctsep.search.tree import Tree
from mctsep.train.datasets import dpo_rows, write_jsonl

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parent / "2026-12-23-webshop-skip-idle" / "run"
AFTER_DPO = ("iter_1/adapter", "iter_1/dpo_train.jsonl", "iter_1/dpo_heldout.jsonl",
             "iter_1/dpo_log.json", "iter_1/preference.json", "iter_1/eval", "ablation")
TIMINGS_AFTER_DPO = ("iteration 1: DPO on P", "iteration 1: eval after DPO")


def main(margin: float, run: Path) -> None:
    if run.exists():
        sys.exit(f"{run} exists: remove it first, or pass another RUN folder")
    subprocess.run(["mctsep", "archive", "unpack", str(SOURCE), str(run)], check=True)
    for name in AFTER_DPO:
        path = run / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
    timings_path = run / "timings.json"
    timings = json.loads(timings_path.read_text())
    for stage in TIMINGS_AFTER_DPO:
        timings.pop(stage, None)
    timings_path.write_text(json.dumps(timings, indent=1))

    config_path = run / "config.yaml"
    config = yaml.safe_load(config_path.read_text())
    config["search"]["pair_margin"] = margin
    config_path.write_text(yaml.safe_dump(config, sort_keys=False, allow_unicode=True))
    settings_path = run / "settings.json"
    settings = json.loads(settings_path.read_text())
    settings["settings"]["search.pair_margin"] = margin
    settings_path.write_text(json.dumps(settings, indent=1))

    cfg = load_config(run)
    search = run / "iter_1" / "search"
    trees = [Tree.load(p) for p in sorted((search / "trees").glob("*.json"))]
    s = cfg.search
    by_task = {t.task.id: preference_pairs(t, s.pair_margin, s.pair_min_visits, s.pair_rule)
               for t in trees}
    pairs = [p for ps in by_task.values() for p in ps]
    n = write_jsonl(search / "dpo.jsonl", dpo_rows(pairs, cfg.policy))
    summary_path = search / "summary.json"
    summary = json.loads(summary_path.read_text())
    for row in summary:
        row["pairs"] = len(by_task.get(row["task"], []))
    summary_path.write_text(json.dumps(summary, indent=1))
    tasks = sum(1 for ps in by_task.values() if ps)
    print(f"P under pair_rule {s.pair_rule}, pair_margin {margin}: {n} pairs from {tasks} of "
          f"{len(trees)} trees -> {search / 'dpo.jsonl'}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 0.05,
         Path(sys.argv[2]) if len(sys.argv) > 2 else Path("runs/webshop_margin"))
