"""Copy WebShop's small set from a read-only folder into the official layout, once.

The source is what ``../shared/webshop/`` holds (its README gives provenance): the 1000 product
records (``items_shuffle_1000.reconstructed.json``, or an original ``items_shuffle_1000.json``),
the synthetic instructions, the human instructions of the small set, and the search engine's
documents (gzipped). ``data/reviews.json`` is not among them; WebShop's loader copies each
product's reviews and rating from it into the product, and the documents file holds those
products after loading, so the reviews file is rebuilt from the documents (same values, the
loader's ``score`` / ``body`` fields mapped back to ``stars`` / ``review``).

Every file is written atomically and a marker records the sources' sizes, so a second call is a
no-op and an interrupted one leaves no half-written file.
"""

from __future__ import annotations

import gzip
import json
import shutil
from pathlib import Path

from mctsep.core.atomic import atomic_open, write_json
from mctsep.core.errors import EnvError
from mctsep.envs.webshop.layout import (
    DOCUMENTS,
    HUMAN_INSTRUCTIONS,
    INSTRUCTIONS,
    PRODUCTS,
    REVIEWS,
)

MARKER = ".mctsep-unpacked.json"
# layout path -> source names tried in order (original names first)
SOURCES: dict[str, tuple[str, ...]] = {
    PRODUCTS: ("items_shuffle_1000.json", "items_shuffle_1000.reconstructed.json"),
    INSTRUCTIONS: ("items_ins_v2_1000.json",),
    HUMAN_INSTRUCTIONS: ("items_human_ins.json", "items_human_ins.small1000.json"),
    DOCUMENTS: ("search_engine/resources_1k/documents.jsonl",
                "search_engine/resources_1k_documents.jsonl.gz"),
}


def _find(source: Path, names: tuple[str, ...]) -> Path | None:
    return next((source / n for n in names if (source / n).is_file()), None)


def _copy(src: Path, dst: Path) -> None:
    opener = gzip.open if src.suffix == ".gz" else open
    with opener(src, "rt", encoding="utf-8") as fin, atomic_open(dst) as fout:
        shutil.copyfileobj(fin, fout)


def reviews_from_documents(documents: Path) -> list[dict]:
    """``reviews.json`` as WebShop's loader reads it, from the loaded products in the documents."""
    rows = []
    with documents.open(encoding="utf-8") as fh:
        for line in fh:
            product = json.loads(line)["product"]
            reviews = []
            for r in product.get("Reviews", []):
                r = dict(r)
                r["stars"] = r.pop("score")
                r["review"] = r.pop("body")
                reviews.append(r)
            rows.append({"asin": product["asin"], "reviews": reviews,
                         "average_rating": product.get("Rating", "N.A.")})
    return rows


def unpack_webshop(source: Path, dest: Path) -> list[str]:
    """Lay out ``source``'s WebShop files under ``dest``; return the layout paths written."""
    found = {target: _find(source, names) for target, names in SOURCES.items()}
    missing = [names[0] for target, names in SOURCES.items()
               if found[target] is None and target != HUMAN_INSTRUCTIONS]
    if missing:
        raise EnvError(f"{source} is not a WebShop data folder: no {', '.join(missing)} "
                       "(pass the folder that holds items_shuffle_1000*.json, "
                       "items_ins_v2_1000.json and search_engine/)")
    fingerprint = {t: (p.name, p.stat().st_size) for t, p in found.items() if p is not None}
    marker = dest / MARKER
    if marker.exists() and json.loads(marker.read_text()) == {k: list(v) for k, v in
                                                              fingerprint.items()}:
        return []
    written = []
    for target, path in found.items():
        if path is not None:
            _copy(path, dest / target)
            written.append(target)
    if found[HUMAN_INSTRUCTIONS] is None:  # WebShop's loader opens it even for synthetic goals
        write_json(dest / HUMAN_INSTRUCTIONS, {})
        written.append(HUMAN_INSTRUCTIONS)
    write_json(dest / REVIEWS, reviews_from_documents(dest / DOCUMENTS))
    written.append(REVIEWS)
    write_json(marker, {k: list(v) for k, v in fingerprint.items()}, indent=1)
    return written
