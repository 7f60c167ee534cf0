"""Diagnostic, not the algorithm: the margin run's DPO stage on planner-corrected labels.

    python oracle_dpo.py RUN_DIR SEARCH48 AUDIT_JSON OUT_DIR
    # RUN_DIR: the margin_dpo.py run; AUDIT_JSON: `mctsep audit` of SEARCH48's training rows

Same decision points and the same training config as RUN_DIR's DPO stage, but each training
pair relabelled by the planner (`mctsep audit`): pairs it agrees with kept, pairs it disagrees
with swapped, ties dropped. If DPO on these still does not raise the held-out accuracy, what
limits it is not P's label noise but how little 12 tasks' pairs say about 13 others.
"""

import json
import sys
from dataclasses import asdict
from pathlib import Path

import yaml

from mctsep.config import RunConfig
from mctsep.train.datasets import read_jsonl
from mctsep.train.dpo import train_dpo
from mctsep.train.preference import preference_metrics, preference_record


def key(row: dict) -> tuple:
    return (row["task"], tuple(row["actions"]), row["chosen"][-1]["content"],
            row["rejected"][-1]["content"])


def main(run: Path, search48: Path, audit: Path, out: Path) -> None:
    cfg = RunConfig(**yaml.safe_load((run / "config.yaml").read_text()))
    # the audit's rows are its input rows, in order
    audited = read_jsonl(search48 / "iter_1/dpo_train.jsonl.gz")
    verdicts = {key(r): a["verdict"] for r, a in
                zip(audited, json.loads(audit.read_text())["rows"], strict=True)}
    relabelled = []
    for row in read_jsonl(run / "iter_1/dpo_train.jsonl"):
        verdict = verdicts[key(row)]
        if verdict == "agree":
            relabelled.append(row)
        elif verdict == "disagree":
            relabelled.append({**row, "chosen": row["rejected"], "rejected": row["chosen"]})
    held = read_jsonl(run / "iter_1/dpo_heldout.jsonl")
    out.mkdir(parents=True, exist_ok=True)
    print(f"{len(relabelled)} relabelled training pairs; {len(held)} held out")
    result = train_dpo(None, relabelled, out / "adapter", cfg.train,
                       adapter=run / "iter_1/adapter_sft")
    (out / "dpo_log.json").write_text(json.dumps(result.log_history, indent=1))
    before = json.loads((run / "iter_1/preference.json").read_text())["before"]
    after = asdict(preference_metrics(None, out / "adapter", held))
    record = preference_record(before, after, len(held), len(relabelled))
    (out / "preference.json").write_text(json.dumps(record, indent=1))
    print("accuracy", before["accuracy"], "->", after["accuracy"], record["flips"])


if __name__ == "__main__":
    main(*(Path(a) for a in sys.argv[1:5]))
