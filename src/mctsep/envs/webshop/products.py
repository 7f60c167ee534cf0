"""WebShop's product catalogue: a port of ``load_products`` (``web_agent_site/engine/engine.py``).

The records the engine renders, the reward scores and the goals are built from must be exactly
WebShop's, so this is a line-by-line port over the official files (``layout``): products from
``data/items_shuffle_1000.json`` (keys cleaned as ``clean_product_keys`` does), reviews and
ratings from ``data/reviews.json``, attributes and synthetic instructions from
``data/items_ins_v2_1000.json``, human instructions from ``data/items_human_ins.json``. Every
product gets ``Title``, ``Description``, ``Reviews``, ``Rating``, ``BulletPoints``, parsed
``pricing`` and its ``Price`` tag, ``options`` (lower-cased, ``/`` -> `` | ``),
``option_to_image``, ``Attributes`` (``['DUMMY_ATTR']`` when the file has none), ``MainImage``
and a lower-cased ``query``. tests/envs/webshop/test_products.py checks all 1000 against the
``product`` field of ``search_engine/resources_1k/documents.jsonl``, which is WebShop's own
``load_products`` output.

Where it differs from WebShop, and why:

* WebShop keeps either the human instructions (``instructions``) or the synthetic ones
  (``instruction_text``, ``instruction_attributes``), chosen by its ``human_goals`` flag; we
  keep both on every product, so either goal set (``goals``) can be built from one catalogue.
  A product missing from the instructions file gets ``instruction_text = None`` (WebShop's
  synthetic mode would raise a KeyError).
* ``generate_product_prices`` draws the price of a product with a price range from the
  *unseeded* global ``random`` in WebShop, so its prices (and, through them, the goals' price
  limits) change from run to run; here they come from ``random.Random(seed)`` (``PRICE_SEED``),
  in the same order, so every machine gets the same prices.
* WebShop prefers a preprocessed ``DEFAULT_ALL_PRODS_PATH`` file when it exists; the official
  layout has none, so it is not looked for.
* A malformed file raises ``EnvError`` naming the file and the fix, not a bare KeyError.

The catalogue is loaded once per process and data folder (``load_catalog``): it is read-only
after loading, and engines, goals and the reward all share the same dicts. Do not mutate them.
"""

from __future__ import annotations

import functools
import json
import random
import re
from collections import defaultdict
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

from mctsep.core.errors import EnvError
from mctsep.envs.webshop.layout import (
    HUMAN_INSTRUCTIONS,
    INSTRUCTIONS,
    PRODUCTS,
    REVIEWS,
    UNPACK_HINT,
    data_root,
)

PRICE_SEED = 0  # seeds generate_product_prices (WebShop: unseeded global random)
DEFAULT_PRICE = 100.0

# clean_product_keys: fields WebShop drops before anything reads a product.
CLEANED_KEYS = (
    "product_information",
    "brand",
    "brand_url",
    "list_price",
    "availability_quantity",
    "availability_status",
    "total_reviews",
    "total_answered_questions",
    "seller_id",
    "seller_name",
    "fulfilled_by_amazon",
    "fast_track_message",
    "aplus_present",
    "small_description_old",
)

Product = dict[str, Any]


@dataclass(frozen=True)
class Catalog:
    """WebShop's ``all_products``, ``product_item_dict``, ``product_prices`` and
    ``attribute_to_asins``, for one data folder.

    ``products`` keeps file order (goals are built in that order); ``by_asin`` maps an ASIN to
    the same dict; ``prices`` is the price a purchase is scored at; ``attribute_to_asins`` backs
    WebShop's ``<a> attribute`` search.
    """

    root: Path
    products: list[Product]
    by_asin: dict[str, Product]
    prices: dict[str, float]
    attribute_to_asins: dict[str, frozenset[str]] = field(repr=False)

    def __len__(self) -> int:
        return len(self.products)


def _read_json(root: Path, name: str, kind: type) -> Any:
    path = root / name
    fix = f"restore the file from WebShop's data set-up, or run {UNPACK_HINT}"
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except FileNotFoundError:
        raise EnvError(f"WebShop file missing: {path}; {fix}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise EnvError(f"corrupt WebShop file {path}: not valid JSON ({exc}); {fix}") from None
    if not isinstance(data, kind):
        raise EnvError(f"corrupt WebShop file {path}: it holds a JSON {type(data).__name__}, "
                       f"expected a {kind.__name__}; {fix}")
    return data


def _parse_pricing(raw: Any) -> tuple[list[float], str]:
    """``pricing`` and the ``Price`` tag exactly as load_products makes them."""
    if raw is None or not raw:
        return [DEFAULT_PRICE], f"${DEFAULT_PRICE}"
    pricing = [float(Decimal(re.sub(r"[^\d.]", "", price))) for price in raw.split("$")[1:]]
    if len(pricing) == 1:
        return pricing, f"${pricing[0]}"
    return pricing[:2], f"${pricing[0]} to ${pricing[1]}"


def _options(customization_options: Any) -> tuple[dict[str, list[str]], dict[str, Any]]:
    options: dict[str, list[str]] = {}
    option_to_image: dict[str, Any] = {}
    if customization_options:
        for option_name, option_contents in customization_options.items():
            if option_contents is None:
                continue
            values = []
            for content in option_contents:
                value = content["value"].strip().replace("/", " | ").lower()
                values.append(value)
                option_to_image[value] = content.get("image", None)
            options[option_name.lower()] = values
    return options, option_to_image


def load_products(root: Path) -> list[Product]:
    """WebShop's ``load_products`` over the files under ``root``, both instruction sets kept."""
    products = _read_json(root, PRODUCTS, list)
    reviews = _read_json(root, REVIEWS, list)
    attributes = _read_json(root, INSTRUCTIONS, dict)
    human_attributes = _read_json(root, HUMAN_INSTRUCTIONS, dict)

    all_reviews: dict[str, Any] = {}
    all_ratings: dict[str, Any] = {}
    try:
        for r in reviews:
            all_reviews[r["asin"]] = r["reviews"]
            all_ratings[r["asin"]] = r["average_rating"]
    except (KeyError, TypeError) as exc:
        raise EnvError(f"corrupt WebShop file {root / REVIEWS}: a record lacks {exc} (each "
                       "needs asin, reviews, average_rating); rebuild it with "
                       f"{UNPACK_HINT}") from None

    loaded: list[Product] = []
    seen: set[str] = set()
    for i, p in enumerate(products):
        try:
            loaded_p = _load_one(p, all_reviews, all_ratings, attributes, human_attributes)
        except (KeyError, TypeError, AttributeError, IndexError, InvalidOperation) as exc:
            raise EnvError(
                f"corrupt WebShop file {root / PRODUCTS}: product #{i} cannot be loaded "
                f"({type(exc).__name__}: {exc}); restore the file from WebShop's data set-up"
            ) from None
        if loaded_p is None:
            continue
        if loaded_p["asin"] in seen:
            continue
        seen.add(loaded_p["asin"])
        loaded.append(loaded_p)
    return loaded


def _load_one(
    p: dict[str, Any],
    all_reviews: dict[str, Any],
    all_ratings: dict[str, Any],
    attributes: dict[str, Any],
    human_attributes: dict[str, Any],
) -> Product | None:
    asin = p["asin"]
    if asin == "nan" or len(asin) > 10:
        return None
    for key in CLEANED_KEYS:
        p.pop(key, None)
    for key in ("category", "query", "product_category"):  # load_products reads all three
        p[key] = p[key]

    p["Title"] = p["name"]
    p["Description"] = p["full_description"]
    p["Reviews"] = all_reviews.get(asin, [])
    p["Rating"] = all_ratings.get(asin, "N.A.")
    for r in p["Reviews"]:
        if "score" not in r:
            r["score"] = r.pop("stars")
        # WebShop's quirk, kept: a review without "review" gets an empty body.
        r["body"] = "" if "review" not in r else r.pop("review")
    small = p["small_description"]
    p["BulletPoints"] = small if isinstance(small, list) else [small]

    p["pricing"], p["Price"] = _parse_pricing(p.get("pricing"))
    p["options"], p["option_to_image"] = _options(p["customization_options"])

    ins = attributes.get(asin)
    if ins is not None and "attributes" in ins:
        p["Attributes"] = ins["attributes"]
    else:
        p["Attributes"] = ["DUMMY_ATTR"]
    if asin in human_attributes:
        p["instructions"] = human_attributes[asin]
    p["instruction_text"] = (ins or {}).get("instruction", None)
    p["instruction_attributes"] = (ins or {}).get("instruction_attributes", None)

    p["MainImage"] = p["images"][0]
    p["query"] = p["query"].lower().strip()
    return p


def generate_product_prices(products: list[Product], seed: int = PRICE_SEED) -> dict[str, float]:
    """WebShop's ``generate_product_prices`` with a seeded ``random.Random(seed)`` (WebShop
    draws from the unseeded global ``random``): one ``uniform`` per product with a range."""
    rng = random.Random(seed)
    prices: dict[str, float] = {}
    for product in products:
        pricing = product["pricing"]
        if not pricing:
            price = DEFAULT_PRICE
        elif len(pricing) == 1:
            price = pricing[0]
        else:
            price = rng.uniform(*pricing[:2])
        prices[product["asin"]] = price
    return prices


def load_catalog(data_path: str | Path | None = None, seed: int = PRICE_SEED) -> Catalog:
    """The catalogue of the WebShop folder ``data_path`` (else ``$WEBSHOP_DATA``), loaded once
    per process and resolved folder."""
    return _load_catalog(data_root(data_path).resolve(), seed)


@functools.lru_cache(maxsize=8)
def _load_catalog(root: Path, seed: int) -> Catalog:
    products = load_products(root)
    attribute_to_asins: defaultdict[str, set[str]] = defaultdict(set)
    for p in products:
        for a in p["Attributes"]:
            attribute_to_asins[a].add(p["asin"])
    return Catalog(
        root=root,
        products=products,
        by_asin={p["asin"]: p for p in products},
        prices=generate_product_prices(products, seed),
        attribute_to_asins={a: frozenset(s) for a, s in attribute_to_asins.items()},
    )
