"""alf2d's DPO stage again with dpo_epochs 2 (same rows, SFT adapter, config otherwise)."""
import json
from dataclasses import asdict
from pathlib import Path

from mctsep.config import RunConfig
from mctsep.train.dpo import train_dpo
from mctsep.train.evaluate import flips, preference_metrics
import yaml

src = Path("/work/runs/alf2d")
out = Path("/work/runs/alf2e")
cfg = RunConfig(**yaml.safe_load((src / "config.yaml").read_text()))
train_cfg = cfg.train.model_copy(update={"dpo_epochs": 2.0})
(out / "train_config.json").write_text(json.dumps(train_cfg.model_dump(mode="json"), indent=1))
read = lambda p: [json.loads(line) for line in p.read_text().splitlines()]
train = read(src / "iter_1/dpo_train.jsonl")
held = read(src / "iter_1/dpo_heldout.jsonl")
result = train_dpo(None, train, out / "adapter", train_cfg, adapter=src / "iter_1/adapter_sft")
(out / "dpo_log.json").write_text(json.dumps(result.log_history, indent=1))
before = json.loads((src / "iter_1/preference.json").read_text())["before"]
after = asdict(preference_metrics(None, out / "adapter", held))
(out / "preference.json").write_text(json.dumps(
    {"before": before, "after": after, "flips": flips(before["row_gaps"], after["row_gaps"]),
     "rows": len(held), "train_rows": len(train)}, indent=1))
print("accuracy", before["accuracy"], "->", after["accuracy"], flips(before["row_gaps"], after["row_gaps"]))
