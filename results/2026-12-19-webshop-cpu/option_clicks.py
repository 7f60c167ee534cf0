"""How often an evaluated agent buys before clicking every option its goal asks for.

For each episode that bought: the distinct option clicks on the last product page opened before
Buy Now, against the number of options in the goal (`goal_options`). Usage (needs
$WEBSHOP_DATA; the archive's episodes are gzipped, a run folder's are not):

    python option_clicks.py run/iter_0/eval run/iter_1/eval_sft
"""

from __future__ import annotations

import gzip
import json
import sys
from pathlib import Path

from pair_kinds import kind

from mctsep.envs.webshop.goals import WebShopTasks, parse_task_id


def episodes(folder: Path) -> list[dict]:
    found = []
    for path in sorted((folder / "episodes").iterdir()):
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt") as fh:
            found.append(json.load(fh))
    return found


def main(folders: list[Path]) -> None:
    goals = WebShopTasks().goals
    print("| evaluation | bought | of them, fewer option clicks than the goal asks | share |"
          " ran to the step cap |\n|---|---|---|---|---|")
    for folder in folders:
        bought = short = capped = 0
        for e in episodes(folder):
            acts = e["actions"]
            if "click[buy now]" not in acts:
                capped += e["steps"] >= 15
                continue
            bought += 1
            buy = acts.index("click[buy now]")
            opened = [j for j, a in enumerate(acts[:buy]) if kind(a) == "open a result"]
            page = acts[opened[-1] + 1 : buy] if opened else []
            clicked = {a for a in page if kind(a) == "option"}
            short += len(clicked) < len(goals[parse_task_id(e["task"])[1]]["goal_options"])
        print(f"| {folder} | {bought} | {short} | {short / max(bought, 1):.2f} | {capped} |")


if __name__ == "__main__":
    main([Path(p) for p in sys.argv[1:]])
