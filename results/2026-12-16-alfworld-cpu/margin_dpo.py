"""search48's iteration again with `search.pair_margin: 0.1`, from search48's archived B and P.

    python margin_dpo.py SEARCH48 RUN_DIR    # SEARCH48: results/2026-12-15-alfworld-cpu/search48

RUN_DIR must hold search48's config.yaml and its phase-1 adapter (iter_0/adapter, re-trained
with `Pipeline.expert_sft`, since adapters are not archived). The margin keeps the pairs whose
Q values differ by more than 0.1, which is what `mctsep search` writes with that setting: P is a
filter of the tree's pairs, and the trees are the archived search's. It was chosen from the
planner audit of the TRAINING rows only (`mctsep audit`, README): agreement 0.73 at margin 0,
0.76 at 0.1, 0.77 at 0.15, 0.73 at 0.2. The held-out split is by task, as in the loop.
"""

import json
import sys
from pathlib import Path

import yaml

from mctsep.collect import resolve_task
from mctsep.config import RunConfig
from mctsep.core.atomic import write_json
from mctsep.pipeline import Pipeline
from mctsep.train.datasets import read_jsonl, sft_rows, write_jsonl
from mctsep.train.expert import replayed_trajectory

MARGIN = 0.1


def main(src: Path, root: Path) -> None:
    cfg = RunConfig(**yaml.safe_load((root / "config.yaml").read_text()))
    cfg = cfg.model_copy(update={"search": cfg.search.model_copy(update={"pair_margin": MARGIN})})
    (root / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    pipe = Pipeline(cfg, root)
    search = pipe.layout.search(1)
    search.mkdir(parents=True, exist_ok=True)
    archived = src / "iter_1"
    # B: trajectories.jsonl keeps actions only; replay them for the observations.
    trajectories = []
    for row in read_jsonl(archived / "search/trajectories.jsonl"):
        task = resolve_task(row["task"])
        found = replayed_trajectory(pipe.env, task, row["actions"], cfg.search.exclude_actions,
                                    row["source"])
        if found is None:
            raise SystemExit(f"{task.id}: the archived trajectory no longer wins on replay")
        trajectories.append(found)
    write_jsonl(search / "sft.jsonl", sft_rows(trajectories, cfg.policy))
    pairs = [r for name in ("dpo_train", "dpo_heldout")
             for r in read_jsonl(archived / f"{name}.jsonl.gz")]
    kept = [r for r in pairs if r["q_chosen"] > r["q_rejected"] + MARGIN]
    write_jsonl(search / "dpo.jsonl", kept)
    write_json(search / "summary.json", json.loads((archived / "search/summary.json").read_text()))
    print(f"B: {len(trajectories)} trajectories; P: {len(kept)} of {len(pairs)} pairs kept")
    pipe.sft_on_b(1)
    pipe.dpo_on_p(1)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
