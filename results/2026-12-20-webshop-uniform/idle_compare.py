"""Does ``search.skip_idle`` fix the rollouts that re-click one option? Tree by tree.

The run's search (``search.skip_idle: false``) left 11 pairs in P that prefer Buy Now over a goal
option on the goal's own product, because the greedy rollouts under the option click clicked it
again until the horizon ran out (lab notes, "What the search found"). This re-reads the same
tasks searched again with ``skip_idle: true`` (``mctsep search --task ...``, same config and
expert-SFT adapter; the search is deterministic, so the archived trees are the control) and
prints, per setting: trees won (the searched episode bought the goal), trees where some rollout
won (B is not empty), |B|, |P|, rollouts, rollouts that click one option twice in a
row, rollouts that end at the horizon without a purchase, and the wrong Buy Now pairs of
``buy_pairs.py``. Usage (needs $WEBSHOP_DATA):

    python idle_compare.py run/iter_1/search idle_on
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "2026-12-19-webshop-cpu"))

from buy_pairs import WRONG, classify  # noqa: E402
from pair_kinds import kind  # noqa: E402

from mctsep.envs.webshop.goals import WebShopTasks, parse_task_id  # noqa: E402
from mctsep.search.tree import Tree  # noqa: E402


def text(folder: Path, name: str) -> str:
    """``folder/name`` as a search wrote it, or gzipped as an archive keeps it."""
    path = folder / name if (folder / name).exists() else folder / f"{name}.gz"
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as fh:
        return fh.read()


def rows(folder: Path, name: str) -> list[dict]:
    return [json.loads(line) for line in text(folder, name).splitlines()]


def tree_file(folder: Path, task: str) -> Path:
    stem = f"synthetic-{parse_task_id(task)[1]:05d}.json"
    plain = folder / "trees" / stem
    return plain if plain.exists() else plain.with_suffix(".json.gz")


def repeats(actions: list[str]) -> bool:
    return any(a == b and kind(a) == "option" for a, b in zip(actions, actions[1:], strict=False))


def measure(folder: Path, tasks: list[str], goals: dict) -> dict[str, int]:
    keep = set(tasks)
    out = dict.fromkeys(("trees", "won", "a success found", "|B|", "|P|", "rollouts",
                         "re-click an option", "horizon, nothing bought", "wrong Buy Now pairs"),
                        0)
    for task in tasks:
        tree = Tree.load(tree_file(folder, task))
        out["trees"] += 1
        out["won"] += int(tree.stats["won"] == 1.0)
        for node in tree.nodes:
            for r in node.rollouts:
                out["rollouts"] += 1
                out["re-click an option"] += repeats(r.actions)
                out["horizon, nothing bought"] += not r.done
    found = [r["task"]["id"] for r in rows(folder, "trajectories.jsonl") if r["task"]["id"] in keep]
    out["|B|"], out["a success found"] = len(found), len(set(found))
    pairs = [p for p in rows(folder, "dpo.jsonl") if p["task"] in keep]
    out["|P|"] = len(pairs)
    out["wrong Buy Now pairs"] = sum(classify(p, goals) == WRONG for p in pairs)
    return out


def main(control: Path, treated: Path) -> None:
    tasks = [r["task"] for r in json.loads(text(treated, "summary.json"))]
    goals = WebShopTasks().goals
    before, after = measure(control, tasks, goals), measure(treated, tasks, goals)
    print(f"| measure ({len(tasks)} tasks) | skip_idle false (the run) | skip_idle true |")
    print("|---|---|---|")
    for key in before:
        print(f"| {key} | {before[key]} | {after[key]} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
