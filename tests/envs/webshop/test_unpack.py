"""../shared/webshop -> the official layout: once, atomically, with clear errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from mctsep.core.errors import EnvError
from mctsep.envs.webshop.layout import DOCUMENTS, HUMAN_INSTRUCTIONS, PRODUCTS, REVIEWS, data_root
from mctsep.envs.webshop.products import load_products
from mctsep.envs.webshop.unpack import unpack_webshop

SHARED = Path(__file__).resolve().parents[3].parent / "shared" / "webshop"


@pytest.fixture(scope="module")
def shared() -> Path:
    if not (SHARED / "items_ins_v2_1000.json").is_file():
        pytest.skip(f"{SHARED} is not here (the unpack reads WebShop's small set from it)")
    return SHARED


def test_unpack_lays_out_the_files_once(shared: Path, tmp_path: Path) -> None:
    dest = tmp_path / "ws"
    written = unpack_webshop(shared, dest)
    assert set(written) >= {PRODUCTS, DOCUMENTS, HUMAN_INSTRUCTIONS, REVIEWS}
    assert data_root(dest) == dest
    assert unpack_webshop(shared, dest) == []  # the marker matches: nothing to do
    documents = [json.loads(line) for line in (dest / DOCUMENTS).open()]
    assert len(documents) == 1000
    # reviews.json rebuilt from the documents loads back into the same products
    by_asin = {d["product"]["asin"]: d["product"] for d in documents}
    for product in load_products(dest)[:50]:
        assert product["Reviews"] == by_asin[product["asin"]]["Reviews"]
        assert product["Rating"] == by_asin[product["asin"]]["Rating"]
    assert not list(dest.rglob("*.tmp"))  # nothing half-written left behind


def test_a_folder_without_webshop_files_is_refused(tmp_path: Path) -> None:
    with pytest.raises(EnvError, match="is not a WebShop data folder.*items_shuffle_1000"):
        unpack_webshop(tmp_path, tmp_path / "ws")


def test_a_missing_file_in_the_layout_names_the_file_and_the_fix(shared: Path,
                                                                 tmp_path: Path) -> None:
    dest = tmp_path / "ws"
    unpack_webshop(shared, dest)
    (dest / DOCUMENTS).unlink()
    with pytest.raises(EnvError, match="documents.jsonl missing.*unpack-webshop"):
        data_root(dest)
    with pytest.raises(EnvError, match="WEBSHOP_DATA is not set"):
        data_root("")
    shutil.rmtree(dest)
