"""Diagnostic, not the loop's split: does search48's DPO stage raise accuracy on held-out
decision points of the tasks it trained on?

    python within_task_dpo.py RUN_DIR SEARCH48 OUT_DIR
    # RUN_DIR: the margin_dpo.py run (for its config and SFT-on-B adapter, = search48's)

The loop holds out whole tasks. Here all of search48's 256 pairs are split by decision point
(task + actions so far; a third held out by hash), so held-out rows come from tasks whose other
decision points were trained on. Same config, labels as P has them.
"""

import hashlib
import json
import sys
from dataclasses import asdict
from pathlib import Path

import yaml

from mctsep.config import RunConfig
from mctsep.train.datasets import read_jsonl
from mctsep.train.dpo import train_dpo
from mctsep.train.preference import preference_metrics, preference_record


def held(row: dict) -> bool:
    point = json.dumps([row["task"], row["actions"]])
    return hashlib.sha256(f"0:{point}".encode()).digest()[0] / 256 < 0.34


def main(run: Path, search48: Path, out: Path) -> None:
    cfg = RunConfig(**yaml.safe_load((run / "config.yaml").read_text()))
    rows = [r for name in ("dpo_train", "dpo_heldout")
            for r in read_jsonl(search48 / f"iter_1/{name}.jsonl.gz")]
    train = [r for r in rows if not held(r)]
    test = [r for r in rows if held(r)]
    print(f"{len(train)} training pairs, {len(test)} held out, from "
          f"{len({r['task'] for r in test} - {r['task'] for r in train})} tasks not trained on")
    out.mkdir(parents=True, exist_ok=True)
    sft = run / "iter_1/adapter_sft"
    before = asdict(preference_metrics(None, sft, test))
    result = train_dpo(None, train, out / "adapter", cfg.train, adapter=sft)
    (out / "dpo_log.json").write_text(json.dumps(result.log_history, indent=1))
    after = asdict(preference_metrics(None, out / "adapter", test))
    record = preference_record(before, after, len(test), len(train))
    (out / "preference.json").write_text(json.dumps(record, indent=1))
    print("accuracy", before["accuracy"], "->", after["accuracy"], record["flips"])


if __name__ == "__main__":
    main(*(Path(a) for a in sys.argv[1:4]))
