"""Where WebShop's files live under ``$WEBSHOP_DATA``: the official repository's layout.

WebShop reads ``data/items_shuffle_1000.json`` (products), ``data/items_ins_v2_1000.json``
(synthetic instructions and attributes), ``data/items_human_ins.json`` (human instructions),
``data/reviews.json`` and ``search_engine/resources_1k/documents.jsonl`` (the search engine's
input). mctsep keeps those relative paths under one folder, so a user who ran WebShop's own
``setup.sh`` points ``WEBSHOP_DATA`` at their checkout and nothing is copied.
"""

from __future__ import annotations

import os
from pathlib import Path

from mctsep.core.errors import EnvError

ENV_VAR = "WEBSHOP_DATA"
PRODUCTS = "data/items_shuffle_1000.json"
INSTRUCTIONS = "data/items_ins_v2_1000.json"
HUMAN_INSTRUCTIONS = "data/items_human_ins.json"
REVIEWS = "data/reviews.json"
DOCUMENTS = "search_engine/resources_1k/documents.jsonl"
REQUIRED = (PRODUCTS, INSTRUCTIONS, DOCUMENTS)
UNPACK_HINT = (
    "`mctsep data unpack-webshop ../shared/webshop ~/.cache/mctsep/webshop` then "
    "`export WEBSHOP_DATA=~/.cache/mctsep/webshop` (./dev.sh does both)"
)


def data_root(data_path: str | Path | None = None) -> Path:
    """The WebShop folder: ``data_path``, else ``$WEBSHOP_DATA``; every required file checked."""
    raw = data_path if data_path is not None else os.environ.get(ENV_VAR)
    if not raw:
        raise EnvError(f"{ENV_VAR} is not set: point it at a WebShop data folder, e.g. "
                       f"{UNPACK_HINT}")
    root = Path(raw).expanduser()
    missing = [name for name in REQUIRED if not (root / name).is_file()]
    if missing:
        raise EnvError(f"{root} is not a WebShop data folder: {', '.join(missing)} missing; "
                       f"create it with {UNPACK_HINT}")
    return root
