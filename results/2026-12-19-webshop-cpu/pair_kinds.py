"""What P teaches on WebShop: its pairs counted by the kind of the chosen and rejected action.

WebShop has no planner to audit pairs against (ALFWorld's `mctsep audit`), so this tells what
decisions the pairs are about: which result to open, when to buy instead of clicking one more
option, when to page on. Usage (the archive keeps P gzipped):

    python pair_kinds.py run/iter_1/search/dpo.jsonl.gz
"""

from __future__ import annotations

import collections
import gzip
import json
import re
import sys
from pathlib import Path

SUBPAGES = {"description", "features", "reviews", "attributes"}


def kind(action: str) -> str:
    """The page element an action uses, in WebShop's text mode."""
    a = action.strip().lower()
    if a.startswith("search["):
        return "search"
    inner = a.removeprefix("click[").removesuffix("]")
    if inner == "buy now":
        return "buy now"
    if inner in ("next >", "< prev"):
        return "next / prev page"
    if inner == "back to search":
        return "back to search"
    if inner in SUBPAGES:
        return "sub-page"
    if re.fullmatch(r"b0[0-9a-z]{8}", inner):
        return "open a result"
    return "option"


def last_reply(side: list[dict] | str) -> str:
    return side[-1]["content"] if isinstance(side, list) else side


def main(path: Path) -> None:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as fh:
        rows = [json.loads(line) for line in fh]
    counts = collections.Counter(
        (kind(last_reply(r["chosen"])), kind(last_reply(r["rejected"]))) for r in rows)
    print("| chosen | rejected | pairs | share |\n|---|---|---|---|")
    for (chosen, rejected), n in counts.most_common():
        print(f"| {chosen} | {rejected} | {n} | {n / len(rows):.2f} |")
    print(f"| all | | {len(rows)} | 1.00 |")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
