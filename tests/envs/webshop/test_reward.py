"""WebShop's goal reward on real products of the small set, with hand-checked values.

Every expected number is worked out in a comment from the product's record (the search
engine's documents file holds the products exactly as WebShop's loader makes them) and the
formula ``r_type * (n_att + n_opt + r_price) / (len(attributes) + len(goal_options) + 1)``.
Goals are built the way WebShop's ``get_synthetic_goals`` / ``get_human_goals`` build them.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from rapidfuzz import fuzz

from mctsep.envs.webshop import reward
from mctsep.envs.webshop.normalize import normalize_color
from mctsep.envs.webshop.reward import (
    attribute_reward,
    goal_reward,
    name_nouns,
    option_reward,
    type_reward,
)

SHEIN_DRESS = "B08ZRR3DZT"  # women's dresses; attrs polyester spandex, daily wear
FITFLOP_SANDAL = "B07NZ173GY"  # men's sandals; sizes 11, 12, 12.5, 13
VIRACY_TUNIC = "B07MGB73NJ"  # women's tops; 6 instruction attributes; empty product_category
MINKISSY_TRIMMER = "B087TR48KK"  # no options
PUMPS = "B08R3XSC65"  # women's pumps
FLIP_FLOPS = "B0989VY7D8"  # men's sandals too
TIDEWATER_SANDALS = "B07N7XBN4S"  # men's sandals too
CSU_SHORTS = "B09HX5CD2D"  # has a human instruction


@pytest.fixture(scope="module")
def products(webshop_data: Path) -> dict[str, dict[str, Any]]:
    path = webshop_data / "search_engine" / "resources_1k" / "documents.jsonl"
    with path.open() as f:
        return {doc["id"]: doc["product"] for doc in map(json.loads, f)}


@pytest.fixture(scope="module")
def instructions(webshop_data: Path) -> dict[str, dict[str, Any]]:
    return json.loads((webshop_data / "data" / "items_ins_v2_1000.json").read_text())


@pytest.fixture(scope="module")
def human_instructions(webshop_data: Path) -> dict[str, list[dict[str, Any]]]:
    return json.loads((webshop_data / "data" / "items_human_ins.json").read_text())


def synthetic_goal(
    product: dict[str, Any],
    instruction: dict[str, Any],
    goal_options: dict[str, str],
    price_upper: float = 1000000,
) -> dict[str, Any]:
    """One goal of ``get_synthetic_goals``: one combination of the product's option values."""
    assert list(goal_options) == sorted(product["options"])  # WebShop sorts the option names
    assert all(v in product["options"][k] for k, v in goal_options.items())
    option_text = ", and ".join(f"{k}: {v}" for k, v in goal_options.items())
    option_text = " with " + option_text if option_text else ""
    price_text = f", and price lower than {price_upper:.2f} dollars" if price_upper < 1e6 else ""
    return {
        "asin": product["asin"],
        "category": product["category"],
        "query": product["query"],
        "name": product["Title"],  # the later 'name' key of WebShop's dict literal wins
        "product_category": product["product_category"],
        "instruction_text": f"{instruction['instruction']}{option_text}{price_text}",
        "attributes": instruction["instruction_attributes"],
        "price_upper": price_upper,
        "goal_options": goal_options,
        "weight": 1.0,  # WebShop's attribute-rarity weight; the reward does not read it
    }


def human_goal(
    product: dict[str, Any], instruction: dict[str, Any], price_upper: float = 1000000
) -> dict[str, Any]:
    """One goal of ``get_human_goals``: the options are a list of values."""
    price_text = f", and price lower than {price_upper:.2f} dollars" if price_upper < 1e6 else ""
    return {
        "asin": product["asin"],
        "category": product["category"],
        "query": product["query"],
        "name": product["name"],
        "product_category": product["product_category"],
        "instruction_text": instruction["instruction"].strip(".") + price_text,
        "attributes": instruction["instruction_attributes"],
        "price_upper": price_upper,
        "goal_options": instruction["instruction_options"],
        "weight": 1,
    }


# --- normalize_color and the fuzzy score -------------------------------------------------


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        # WebShop's own normalize tests
        ("", ""),
        ("black forest", "black"),
        ("violet lavender", "lavender"),
        ("steelivy fuchsia", "fuchsia"),  # "steel" and "ivy" come after "fuchsia" in the list
        ("123alabaster", "alabaster"),
        ("webshop", "webshop"),
        # list order, not position in the string, decides
        ("light blue", "blue"),
        ("heather charcoal", "charcoal"),
        ("plain black", "black"),
        # plain substring tests
        ("sunflowers", "sunflower"),
        ("green2", "green"),
        ("titanium", "tan"),
        ("standard", "tan"),
        # case-sensitive: WebShop lower-cases only afterwards
        ("Black", "Black"),
    ],
)
def test_normalize_color_as_webshop(value: str, expected: str) -> None:
    assert normalize_color(value) == expected


def test_fuzzy_score_is_thefuzz_token_set_ratio() -> None:
    score = reward._fuzzy_score
    # "essential oil" vs "essential oils" (WebShop's test): best pair "essential oil(s)",
    # 2 * 13 / (13 + 14) = 96.3 -> 96
    assert score("essential oils", "essential oil") == 96
    # the processor turns "." into a space: {"12", "5"} contains {"12"} -> 100 (raw rapidfuzz,
    # without processing, gives 2 * 2 / (4 + 2) = 66.7)
    assert score("12.5", "12") == 100
    assert fuzz.token_set_ratio("12.5", "12") == pytest.approx(200 / 3)
    # punctuation only: nothing left after processing -> 0 (rapidfuzz unprocessed: 100)
    assert score("%", "%") == 0
    # force_ascii deletes U+0080-U+00FF: "café" -> "caf"
    assert score("café", "caf") == 100
    # thefuzz rounds before the "> 85" test: 2 * 23 / (27 + 27) = 85.19 -> 85, no match
    a, b = "abcdefghijklmnopqrstuvwxyzq", "abcdefghijklmnopqrstuvw1234"
    assert fuzz.token_set_ratio(a, b) == pytest.approx(2 * 23 / 54 * 100)
    assert score(a, b) == 85
    bare = {"Attributes": [a], "Title": "", "BulletPoints": [], "Description": ""}
    assert attribute_reward(bare, {"attributes": [b]}) == (0.0, 0)


def test_title_nouns_come_from_the_small_tagger(products: dict[str, dict[str, Any]]) -> None:
    # only the components that produce pos_ are loaded
    assert reward._nlp().pipe_names == ["tok2vec", "tagger", "attribute_ruler"]
    assert name_nouns(products[SHEIN_DRESS]["Title"]) == (
        "women", "sexy", "shoulder", "sleeveless", "cutout", "mini", "club", "pencil",
        "bodycon", "dress",
    )  # fmt: skip
    assert name_nouns(products[FITFLOP_SANDAL]["Title"]) == (
        "fitflop", "men", "hollis", "neoprene", "sport", "sandal",
    )  # fmt: skip


# --- the goal's own product ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("asin", "goal_options"),
    [
        (SHEIN_DRESS, {"color": "black", "size": "small"}),
        (FITFLOP_SANDAL, {"color": "light grey", "size": "12.5"}),
        (VIRACY_TUNIC, {"color": "green2", "size": "xx-large"}),
    ],
)
def test_goal_product_with_goal_options_scores_one(
    products: dict[str, dict[str, Any]],
    instructions: dict[str, dict[str, Any]],
    asin: str,
    goal_options: dict[str, str],
) -> None:
    product = products[asin]
    goal = synthetic_goal(product, instructions[asin], goal_options, price_upper=1000.0)
    total, info = goal_reward(product, goal, 1000.0, dict(goal_options), verbose=True)
    # every attribute and option matches, price <= price_upper, r_type 1: (a + o + 1)/(a + o + 1)
    assert total == 1.0
    n_att = len(goal["attributes"])
    denominator = n_att + 2 + 1
    assert info == {
        "r_type": 1.0,
        "r_att": 1.0,
        "w_att": n_att / denominator,
        "query_match": True,
        # Viracy's product_category is "": {""} shares 1 name < 2 (the query still matches)
        "category_match": asin != VIRACY_TUNIC,
        "title_score": 1.0,
        "r_option": 1.0,
        "w_option": 2 / denominator,
        "r_price": True,
        "w_price": 1 / denominator,
    }


# --- wrong options --------------------------------------------------------------------------


def test_wrong_option_lowers_reward_by_formula(
    products: dict[str, dict[str, Any]], instructions: dict[str, dict[str, Any]]
) -> None:
    product = products[SHEIN_DRESS]
    goal = synthetic_goal(product, instructions[SHEIN_DRESS], {"color": "pink", "size": "small"})
    total, info = goal_reward(product, goal, 20.0, {"size": "small", "color": "red"}, verbose=True)
    # size "small" matches exactly; "red" scores 0 against "pink" and "small"; "pink" is in
    # neither title, bullet points nor description: (2 att + 1 opt + 1 price) / (2 + 2 + 1)
    assert total == pytest.approx(4 / 5)
    assert info["r_option"] == 0.5
    assert info["r_att"] == 1.0


def test_goal_option_found_in_the_text_counts_as_matched(
    products: dict[str, dict[str, Any]], instructions: dict[str, dict[str, Any]]
) -> None:
    product = products[SHEIN_DRESS]
    goal = synthetic_goal(product, instructions[SHEIN_DRESS], {"color": "black", "size": "small"})
    # WebShop quirk: buying pink still counts "black", because the bullet points say
    # "Black mini dress": (2 + 2 + 1) / 5
    assert "black mini dress" in " ".join(product["BulletPoints"]).lower()
    assert goal_reward(product, goal, 20.0, {"size": "small", "color": "pink"}) == 1.0
    # both sides are normalised: "navy blue" and "light blue" both become "blue", though
    # unnormalised they score below the threshold (and "blue" is not in the dress's text):
    # best pair "blue" vs "blue navy", 2 * 4 / (4 + 9) = 61.5 -> 62
    assert reward._fuzzy_score("light blue", "navy blue") == 62
    assert option_reward(product, ["light blue"], {"color": "navy blue"}) == (1.0, 1)


# --- size: exact match only -------------------------------------------------------------


def test_size_option_is_exact_match_only(
    products: dict[str, dict[str, Any]], instructions: dict[str, dict[str, Any]]
) -> None:
    sandal = products[FITFLOP_SANDAL]
    goal = synthetic_goal(sandal, instructions[FITFLOP_SANDAL], {"color": "black", "size": "12.5"})
    # size 12 for 12.5: fuzzy would match (score 100), size does not; "12.5" is not in the
    # text: (2 att + 1 opt (black) + 1 price) / (2 + 2 + 1)
    assert reward._fuzzy_score("12.5", "12") == 100
    assert goal_reward(sandal, goal, 30.0, {"color": "black", "size": "12"}) == pytest.approx(0.8)
    # the option name is lower-cased first, so "Size" is exact too
    assert option_reward(sandal, ["black", "12.5"], {"Size": "12"}) == (0.0, 0)
    # the same value under another name is fuzzy-matched
    assert option_reward(sandal, ["black", "12.5"], {"style": "12"}) == (0.5, 1)

    tunic = products[VIRACY_TUNIC]
    goal = synthetic_goal(tunic, instructions[VIRACY_TUNIC], {"color": "black", "size": "xx-large"})
    # "x-large" vs "xx-large" scores 93 but size is exact: (6 att + 1 opt + 1) / (6 + 2 + 1)
    assert reward._fuzzy_score("xx-large", "x-large") == 93
    total = goal_reward(tunic, goal, 20.0, {"size": "x-large", "color": "black"})
    assert total == pytest.approx(8 / 9)


# --- price ------------------------------------------------------------------------------------


def test_price_over_limit_loses_price_term(
    products: dict[str, dict[str, Any]], instructions: dict[str, dict[str, Any]]
) -> None:
    product = products[VIRACY_TUNIC]
    options = {"color": "blue", "size": "medium"}
    goal = synthetic_goal(product, instructions[VIRACY_TUNIC], options, price_upper=30.0)
    total, info = goal_reward(product, goal, 30.01, options, verbose=True)
    # (6 att + 2 opt + 0 price) / (6 + 2 + 1)
    assert total == pytest.approx(8 / 9)
    assert info["r_price"] is False
    assert info["w_price"] == pytest.approx(1 / 9)
    # the limit itself is within: price <= price_upper
    assert goal_reward(product, goal, 30.0, options) == 1.0


def test_price_upper_must_be_positive(
    products: dict[str, dict[str, Any]], instructions: dict[str, dict[str, Any]]
) -> None:
    product = products[SHEIN_DRESS]
    goal = synthetic_goal(product, instructions[SHEIN_DRESS], {"color": "red", "size": "small"})
    goal["price_upper"] = 0  # r_price None: WebShop's sum fails on it too
    with pytest.raises(TypeError):
        goal_reward(product, goal, 10.0, {"color": "red", "size": "small"})


# --- type reward on other products ---------------------------------------------------------


@pytest.mark.parametrize(
    ("goal_asin", "product_asin", "query", "category", "title_score", "r_type"),
    [
        # shared nouns {women} of the 10 dress nouns: 0.1 is not > 0.2 and no query/category
        # match -> 0.5 (0.1 is not < 0.1)
        (SHEIN_DRESS, VIRACY_TUNIC, False, False, 1 / 10, 0.5),
        # {women} of the tunic's 11 nouns: 0.0909 < 0.1 -> 0.1
        (VIRACY_TUNIC, SHEIN_DRESS, False, False, 1 / 11, 0.1),
        # pumps share "Clothing, Shoes & Jewelry" and "Women" (2) and {sexy}: 1 / 10 -> 1.0
        (SHEIN_DRESS, PUMPS, False, True, 1 / 10, 1.0),
        # same query and category, but "sandals"/"mens" are not "sandal"/"men": 0 -> 0.0
        (FITFLOP_SANDAL, FLIP_FLOPS, True, True, 0.0, 0.0),
        # same query and category, {men} of 6 nouns -> 1.0
        (FITFLOP_SANDAL, TIDEWATER_SANDALS, True, True, 1 / 6, 1.0),
        # repeats count: {men} of the trimmer's 20 nouns (15 distinct) -> 0.05 -> 0.1
        (MINKISSY_TRIMMER, FITFLOP_SANDAL, False, False, 1 / 20, 0.1),
    ],
)
def test_type_reward_of_another_product(
    products: dict[str, dict[str, Any]],
    goal_asin: str,
    product_asin: str,
    query: bool,
    category: bool,
    title_score: float,
    r_type: float,
) -> None:
    goal_product = products[goal_asin]
    goal = {k: goal_product[k] for k in ("query", "product_category")}
    goal["name"] = goal_product["Title"]
    assert type_reward(products[product_asin], goal) == {
        "r_type": r_type,
        "query_match": query,
        "category_match": category,
        "title_score": pytest.approx(title_score),
    }


def test_reward_of_another_product(
    products: dict[str, dict[str, Any]], instructions: dict[str, dict[str, Any]]
) -> None:
    tunic_goal = synthetic_goal(
        products[VIRACY_TUNIC], instructions[VIRACY_TUNIC], {"color": "black", "size": "large"}
    )
    total, info = goal_reward(
        products[SHEIN_DRESS], tunic_goal, 20.0, {"size": "large", "color": "black"}, verbose=True
    )
    # the dress has "polyester spandex" only (1 of 6 attributes); "large" and "black" match;
    # r_type 0.1 (title_score 1/11): 0.1 * (1 + 2 + 1) / (6 + 2 + 1)
    assert total == pytest.approx(0.1 * 4 / 9)
    assert info["r_att"] == pytest.approx(1 / 6)
    assert (info["query_match"], info["category_match"]) == (False, False)
    assert info["title_score"] == pytest.approx(1 / 11)

    dress_goal = synthetic_goal(
        products[SHEIN_DRESS], instructions[SHEIN_DRESS], {"color": "black", "size": "small"}
    )
    # the tunic has "polyester spandex" not "daily wear"; "black" matches, "small" is neither
    # an option bought nor in its text; r_type 0.5: 0.5 * (1 + 1 + 1) / (2 + 2 + 1)
    total = goal_reward(
        products[VIRACY_TUNIC], dress_goal, 20.0, {"size": "large", "color": "black"}
    )
    assert total == pytest.approx(0.3)
    # pumps: category match only, no attribute or option: 1.0 * (0 + 0 + 1) / 5
    assert goal_reward(products[PUMPS], dress_goal, 20.0, {}) == pytest.approx(0.2)

    sandal_goal = synthetic_goal(
        products[FITFLOP_SANDAL], instructions[FITFLOP_SANDAL], {"color": "black", "size": "12"}
    )
    # flip flops: "black" is in their title (1 option), but r_type 0.0 zeroes everything
    total, info = goal_reward(products[FLIP_FLOPS], sandal_goal, 20.0, {}, verbose=True)
    assert total == 0.0
    assert info["r_option"] == 0.5


def test_goal_name_without_nouns(products: dict[str, dict[str, Any]]) -> None:
    product = products[SHEIN_DRESS]
    goal = {"query": product["query"], "product_category": "", "name": ""}
    # no desired noun: title_score 0.2, which is not > 0.2; the query match keeps r_type 1.0
    assert type_reward(product, goal) == {
        "r_type": 1.0, "query_match": True, "category_match": False, "title_score": 0.2,
    }  # fmt: skip
    goal["query"] = "something else"
    assert type_reward(product, goal)["r_type"] == 0.5


# --- goals without options, human goals ----------------------------------------------------


def test_goal_without_options(
    products: dict[str, dict[str, Any]], instructions: dict[str, dict[str, Any]]
) -> None:
    product = products[MINKISSY_TRIMMER]
    goal = synthetic_goal(product, instructions[MINKISSY_TRIMMER], {}, price_upper=20.0)
    total, info = goal_reward(product, goal, 20.0, {}, verbose=True)
    # 2 attributes ("non slip", "stainless steel"), no options: (2 + 0 + 1) / (2 + 0 + 1)
    assert total == 1.0
    assert "r_option" not in info and "w_option" not in info
    assert option_reward(product, [], {}) == (None, 0)
    # (2 + 0 + 0) / 3
    assert goal_reward(product, goal, 25.0, {}) == pytest.approx(2 / 3)


def test_human_goal_with_a_list_of_options(
    products: dict[str, dict[str, Any]], human_instructions: dict[str, list[dict[str, Any]]]
) -> None:
    product = products[CSU_SHORTS]
    (instruction,) = human_instructions[CSU_SHORTS]
    goal = human_goal(product, instruction, price_upper=40.0)
    assert goal["goal_options"] == ["heather charcoal", "small"]
    wrong = {"color": "heather grey", "size": "x-large"}
    total, info = goal_reward(product, goal, 30.0, wrong, verbose=True)
    # neither option bought matches ("grey" vs "charcoal" 17, "x-large" not "small"), but
    # "charcoal" is in the title and "small" in the bullet points: (3 + 2 + 1) / (3 + 2 + 1)
    assert total == 1.0
    assert info["w_option"] == pytest.approx(2 / 6)
    # over the price: (3 + 2 + 0) / 6 -- the list's len is the denominator's
    assert goal_reward(product, goal, 45.0, wrong) == pytest.approx(5 / 6)
