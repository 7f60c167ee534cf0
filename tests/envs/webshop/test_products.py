"""The product catalogue is WebShop's own ``load_products`` output, product for product."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from mctsep.core.errors import EnvError
from mctsep.envs.webshop.layout import DOCUMENTS, REQUIRED, REVIEWS
from mctsep.envs.webshop.products import generate_product_prices, load_catalog


@pytest.fixture(scope="module")
def catalog(webshop_data: Path):
    return load_catalog(webshop_data)


def test_every_product_equals_webshops_loaded_product(catalog, webshop_data: Path) -> None:
    # documents.jsonl holds WebShop's load_products(human_goals=True) output per product
    with open(webshop_data / DOCUMENTS, encoding="utf-8") as f:
        docs = [json.loads(line) for line in f]
    assert len(docs) == len(catalog.products) == 1000
    for doc, product in zip(docs, catalog.products, strict=True):
        assert doc["id"] == product["asin"]
        expected = doc["product"]
        assert {k: product[k] for k in expected} == expected, product["asin"]


def test_both_instruction_sets_are_kept(catalog) -> None:
    synthetic = [p for p in catalog.products if p["instruction_text"] is not None]
    human = [p for p in catalog.products if "instructions" in p]
    assert len(synthetic) == 415
    assert len(human) == 13
    assert all(p["instruction_attributes"] for p in synthetic)
    # the synthetic fields exist on every product, so either goal set can be built
    assert all("instruction_text" in p and "instruction_attributes" in p for p in catalog.products)


def test_lookup_tables_point_at_the_same_records(catalog) -> None:
    assert list(catalog.by_asin) == [p["asin"] for p in catalog.products]
    assert all(catalog.by_asin[p["asin"]] is p for p in catalog.products)
    assert "B0743JKHBV" in catalog.attribute_to_asins["printing technology"]


def test_prices_are_seeded_and_in_range(catalog) -> None:
    ranged = [p for p in catalog.products if len(p["pricing"]) == 2]
    assert len(ranged) == 93
    for p in catalog.products:
        price = catalog.prices[p["asin"]]
        if len(p["pricing"]) == 1:
            assert price == p["pricing"][0]
        else:
            low, high = sorted(p["pricing"])  # some ranges are written high to low
            assert low <= price <= high
    # seeded: the same seed gives the same prices, another seed moves the ranged ones only
    assert generate_product_prices(catalog.products, 0) == catalog.prices
    other = generate_product_prices(catalog.products, 1)
    moved = {a for a in other if other[a] != catalog.prices[a]}
    assert moved == {p["asin"] for p in ranged}


def test_loaded_once_per_folder(catalog, webshop_data: Path) -> None:
    assert load_catalog(webshop_data) is catalog
    assert load_catalog(str(webshop_data) + "/") is catalog


def _copy_layout(src: Path, dst: Path) -> Path:
    for name in (*REQUIRED, REVIEWS, "data/items_human_ins.json"):
        (dst / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src / name, dst / name)
    return dst


def test_malformed_file_names_the_file_and_the_fix(webshop_data: Path, tmp_path: Path) -> None:
    root = _copy_layout(webshop_data, tmp_path / "ws")
    (root / "data/items_ins_v2_1000.json").write_text("{not json")
    with pytest.raises(EnvError, match=r"items_ins_v2_1000\.json: not valid JSON.*restore"):
        load_catalog(root)


def test_missing_reviews_file_names_the_file(webshop_data: Path, tmp_path: Path) -> None:
    root = _copy_layout(webshop_data, tmp_path / "ws")
    (root / REVIEWS).unlink()
    with pytest.raises(EnvError, match=r"missing: .*reviews\.json.*unpack-webshop"):
        load_catalog(root)


def test_broken_product_record_names_the_file(webshop_data: Path, tmp_path: Path) -> None:
    root = _copy_layout(webshop_data, tmp_path / "ws")
    products = json.loads((root / "data/items_shuffle_1000.json").read_text())
    del products[3]["images"]
    (root / "data/items_shuffle_1000.json").write_text(json.dumps(products))
    with pytest.raises(EnvError, match=r"items_shuffle_1000\.json: product #3 .*images"):
        load_catalog(root)
