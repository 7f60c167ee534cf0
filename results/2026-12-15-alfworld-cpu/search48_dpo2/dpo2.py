"""search48's DPO stage again with dpo_epochs 2: same rows, same SFT adapter, same config else.

    python dpo2.py RUN_DIR OUT_DIR    # RUN_DIR: the search48 run folder (after its DPO stage)

Run as a script rather than `mctsep run --resume` to skip recomputing the "before" metrics (the
same rows and adapter as RUN_DIR's preference.json) and the evaluation.
"""

import json
import sys
from dataclasses import asdict
from pathlib import Path

import yaml

from mctsep.config import RunConfig
from mctsep.train.dpo import train_dpo
from mctsep.train.preference import flips, preference_metrics


def read(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def main(src: Path, out: Path) -> None:
    cfg = RunConfig(**yaml.safe_load((src / "config.yaml").read_text()))
    train_cfg = cfg.train.model_copy(update={"dpo_epochs": 2.0})
    out.mkdir(parents=True, exist_ok=True)
    (out / "train_config.json").write_text(json.dumps(train_cfg.model_dump(mode="json"), indent=1))
    train = read(src / "iter_1/dpo_train.jsonl")
    held = read(src / "iter_1/dpo_heldout.jsonl")
    result = train_dpo(None, train, out / "adapter", train_cfg, adapter=src / "iter_1/adapter_sft")
    (out / "dpo_log.json").write_text(json.dumps(result.log_history, indent=1))
    before = json.loads((src / "iter_1/preference.json").read_text())["before"]
    after = asdict(preference_metrics(None, out / "adapter", held))
    changed = flips(before["row_gaps"], after["row_gaps"])
    (out / "preference.json").write_text(json.dumps(
        {"before": before, "after": after, "flips": changed,
         "rows": len(held), "train_rows": len(train)}, indent=1))
    print("accuracy", before["accuracy"], "->", after["accuracy"], changed)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
