"""Does P teach buying before the goal's options are chosen? Pairs of Buy Now and an option.

The first run's SFT on B learnt to buy before clicking every option its goal asks for
(results/2026-12-19-webshop-cpu/option_clicks.py). This asks the same of P: for every pair whose
two actions are Buy Now and an option click, how many options had been clicked on the product
page open at that state, against how many the goal asks for, whether that page is the goal's own
product, and the two Q estimates. A pair that prefers Buy Now while options are missing teaches
the premature purchase. Usage (needs $WEBSHOP_DATA and the first run's folder beside this one):

    python buy_pairs.py run/iter_1/search/dpo.jsonl.gz
"""

from __future__ import annotations

import collections
import gzip
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "2026-12-19-webshop-cpu"))

from pair_kinds import kind  # noqa: E402

from mctsep.envs.webshop.goals import WebShopTasks, parse_task_id  # noqa: E402


def page_state(actions: list[str]) -> tuple[str, int]:
    """The product opened last in ``actions`` and how many distinct options were clicked on it."""
    opened = [j for j, a in enumerate(actions) if kind(a) == "open a result"]
    if not opened:
        return "", 0
    last = opened[-1]
    product = actions[last].removeprefix("click[").removesuffix("]").lower()
    clicked = {a for a in actions[last + 1 :] if kind(a) == "option"}
    return product, len(clicked)


WRONG = ("buy now over option", "options missing", "goal's product", "goal's option")


def classify(pair: dict, goals: dict) -> tuple[str, str, str, str] | None:
    """A Buy Now / option pair's row of the table (``WRONG``: wrong by WebShop's reward), or
    None for a pair of other kinds."""
    chosen = kind(pair["chosen"][0]["content"])
    rejected = kind(pair["rejected"][0]["content"])
    if {chosen, rejected} != {"buy now", "option"}:
        return None
    goal = goals[parse_task_id(pair["task"])[1]]
    product, clicked = page_state(pair["actions"])
    missing = "options missing" if clicked < len(goal["goal_options"]) else "all clicked"
    own = "goal's product" if product == goal["asin"].lower() else "other product"
    option = pair["chosen" if chosen == "option" else "rejected"][0]["content"]
    wanted = {v.lower() for v in goal["goal_options"].values()}
    right = "goal's option" if option.removeprefix("click[").removesuffix("]") in wanted \
        else "other option"
    return f"{chosen} over {rejected}", missing, own, right


def main(path: Path) -> None:
    goals = WebShopTasks().goals
    rows = collections.Counter()
    q = collections.defaultdict(list)
    with gzip.open(path, "rt") as fh:
        for line in fh:
            pair = json.loads(line)
            key = classify(pair, goals)
            if key is None:
                continue
            rows[key] += 1
            q[key].append((pair["q_chosen"], pair["q_rejected"]))
    print(
        "| preferred | options clicked on the page | page | the option clicked | pairs |"
        " mean Q chosen | mean Q rejected | rejected Q = 0 |\n|---|---|---|---|---|---|---|---|"
    )
    for key, n in sorted(rows.items(), key=lambda kv: -kv[1]):
        qs = q[key]
        zero = sum(r == 0 for _, r in qs)
        print(
            f"| {' | '.join(key)} | {n} | {sum(c for c, _ in qs) / n:.2f} |"
            f" {sum(r for _, r in qs) / n:.2f} | {zero} |"
        )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
